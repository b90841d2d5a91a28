"""The tutorials run end to end in their short mode (DGMC_TUTORIAL_SHORT=1) and print their key checks;
the interactive loop reacts to Meshcat events and stops on its Stop button; `dgmc tutorial` launches one.

Each tutorial asserts its own facts, so a regression fails the tutorial and hence its test here. The
short runs together take under a minute on 2 cores (tutorial 4, the canyon and the homotopy, about half).
"""

import os
import re
import struct
import subprocess
import sys

import pytest
from pydrake.geometry import Meshcat, MeshcatParams

from dgmc_drake.cli import TUTORIALS_DIR, tutorials
from dgmc_drake.viz.interactive import Controls

TUTORIALS = sorted(TUTORIALS_DIR.glob("[0-9]*_*.py"))

# Lines each tutorial prints when its checks pass, and the plots it writes.
EXPECTED = {
    "01_lie_groups": (
        [
            r"halving ξ divides \|exp − cay\| by [\d., ]+ \(third order: 8\)",
            r"lie groups: exp and cay agree to third order",
        ],
        [],
    ),
    "02_integrators": (
        [r"energy drift: variational [-+]?\d\.\de[-+]\d+, RK4 [-+]?\d\.\de[-+]\d+ \(per 1000 s, h = 0\.2 s\)"],
        [],
    ),
    "03_dmoc": (
        [
            r"refinement: the cost changes shrink by [\d., ]+ per doubling of N",
            r"boat, N = 16: SNOPT info 1",
            r"dmoc: reorientation re-solved 2 times, the boat 2 times",
        ],
        ["03_boat.png"],
    ),
    "04_helicopter_canyon": (
        [
            r"canyon: cost 395\.44\d \(stored 395\.44\d\)",
            r"homotopy: 4 stages λ = 1 → 0\.75 → 0\.375 → 0, 419 iterations in all",
            r"stages shown \[3, 0, 3\]",
            r"canyon homotopy: 4 stages replayed, shown \[0, 3\]",
            r"open loop: goal miss \d+\.\d+ m, clearance along the path -\d+\.\d+ m \(a collision\)",
            r"MPC: goal miss 0\.0\d\d m, clearance along the path \+0\.[4-9]\d\d m",
        ],
        ["04_canyon.png"],
    ),
    "05_nonholonomic": (
        [
            r"car: halving h divides our error by [34]\.\d\d",
            r"snakeboard: halving h divides our error by [34]\.\d\d",
            r"nonholonomic: .* gaits solved and re-simulated onto their goals: 2",
        ],
        [],
    ),
    "06_roadmaps": (
        [
            r"roadmap: best cost [\d.]+ at the first path, [\d.]+ after 300 iterations",
            r"roadmaps: .* best paths re-checked after growing: 2",
        ],
        ["06_roadmap_cost.png"],
    ),
    "07_coverage_search": (
        [
            r"visibility from \[5\.0, 10\.0\]: 21\.\d\d m² of the disk's 28\.27 m² \(raster 21\.\d\d m²\)",
            r"coverage: [\d.]+ m² in [\d.]+ s \(horizon 40 s\)",
            r"search: probability of detection 0\.\d+ by t = [\d.]+ s, re-checked from the paths",
            r"coverage and search: trees regrown 3 times for coverage, 2 searches re-checked",
        ],
        ["07_coverage_search.png"],
    ),
}


def short_env(tmp_path):
    return {**os.environ, "DGMC_TUTORIAL_SHORT": "1", "DGMC_TUTORIAL_PLOTS": str(tmp_path)}


def test_every_tutorial_is_listed_and_has_expectations():
    assert [path.stem for path in TUTORIALS] == sorted(EXPECTED)
    assert set(tutorials()) == {
        "lie-groups",
        "integrators",
        "dmoc",
        "helicopter-canyon",
        "nonholonomic",
        "roadmaps",
        "coverage-search",
    }


@pytest.mark.parametrize("path", TUTORIALS, ids=[path.stem for path in TUTORIALS])
def test_tutorial_runs_short(path, tmp_path):
    done = subprocess.run(
        [sys.executable, str(path)], capture_output=True, text=True, timeout=180, cwd=tmp_path, env=short_env(tmp_path)
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "short run: the interactive loop ran" in done.stdout
    lines, plots = EXPECTED[path.stem]
    for line in lines:
        assert re.search(line, done.stdout), f"{path.name} did not print /{line}/:\n{done.stdout[-3000:]}"
    for name in plots:
        png = tmp_path / name
        assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_dgmc_tutorial_launches_one(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "dgmc_drake.cli", "tutorial", "lie-groups"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
        env=short_env(tmp_path),
    )
    assert done.returncode == 0, done.stderr
    assert "lie groups: exp and cay agree to third order" in done.stdout
    listing = subprocess.run(
        [sys.executable, "-m", "dgmc_drake.cli", "list"], capture_output=True, text=True, timeout=120
    )
    assert re.search(
        r"helicopter-canyon +04_helicopter_canyon\.py", listing.stdout.split("tutorials (dgmc tutorial NAME):")[1]
    )


def _msgpack(message):
    """A msgpack map of short strings and floats: what Meshcat's browser page sends."""

    def text(s):
        data = s.encode()
        return bytes([0xA0 | len(data)]) + data

    out = bytes([0x80 | len(message)])
    for key, value in message.items():
        out += text(key) + (text(value) if isinstance(value, str) else b"\xcb" + struct.pack(">d", float(value)))
    return out


def test_the_loop_reacts_to_browser_events_and_stops():
    """A person's session, simulated with Meshcat's private `_InjectWebsocketMessage` hook (the one Drake's
    own tests use): a slider move, a button click, then Stop. Meshcat must be used from its own thread, so
    each event is injected from the callback that handles the previous one."""
    meshcat = Meshcat(MeshcatParams(host="localhost"))
    controls = Controls(meshcat, short=False)
    controls.slider("a", 0.0, 1.0, 0.1, 0.5)
    controls.button("Go")
    # the first click comes while the first call runs (a person clicking during a slow first solve)
    following = {
        "start": {"type": "button", "name": "Go"},
        "Go": {"type": "slider", "name": "a", "value": 0.8},
        "a": {"type": "button", "name": "Stop"},
    }
    seen = []

    def update(values, events):
        seen.append((values, events))
        for event in events:
            meshcat._InjectWebsocketMessage(_msgpack(following[event]))

    assert controls.loop(update, poll_s=0.01) == 3
    assert seen == [({"a": 0.5}, {"start"}), ({"a": 0.5}, {"Go"}), ({"a": 0.8}, {"a"})]
    assert meshcat.GetSliderNames() == [] and meshcat.GetButtonNames() == []  # the loop removed its controls


def test_the_short_loop_plays_its_script_through_meshcat():
    meshcat = Meshcat(MeshcatParams(host="localhost"))
    controls = Controls(meshcat, short=True)
    controls.slider("a", 0.0, 1.0, 0.1, 0.5)
    controls.button("Go")
    seen = []
    calls = controls.loop(
        lambda values, events: seen.append((values, events)), script=[{"a": 0.74}, {"Go"}, {"a": 0.7}]
    )
    # 0.74 is rounded to the slider's step as a browser would; setting the same value again is no event
    assert calls == 3 and seen == [
        ({"a": 0.5}, {"start"}),
        ({"a": pytest.approx(0.7)}, {"a"}),
        ({"a": pytest.approx(0.7)}, {"Go"}),
    ]


def test_bad_controls_are_refused_by_name():
    controls = Controls(Meshcat(MeshcatParams(host="localhost")), short=True)
    with pytest.raises(ValueError, match=r"slider 'b': needs lower < upper and step > 0, got \(1.0, 0.0, step 0.1\)"):
        controls.slider("b", 1.0, 0.0, 0.1, 0.5)
    controls.slider("a", 0.0, 1.0, 0.1, 0.5)
    with pytest.raises(ValueError, match="button 'a': a control of that name already exists"):
        controls.button("a")
    with pytest.raises(ValueError, match=r"script clicks 'Go', which is not a button; buttons: \[\]"):
        controls.loop(lambda values, events: None, script=[{"Go"}])
