"""The tutorials run end to end in their short mode (DGMC_TUTORIAL_SHORT=1) and print their key checks;
the interactive loop reacts to Meshcat events and stops on its Stop button; `dgmc tutorial` launches one.

Each tutorial asserts its own facts, so a regression fails the tutorial and hence its test here. On top,
each tutorial's checker below reads the quantities from its printed lines and asserts them with stated
tolerances, or asserts the physical claim, never an exact solver outcome (an iteration count, the
digits of a cost), so that a faster or different solver does not break a tutorial. The short runs
together take under a minute on 2 cores (tutorial 4, the canyon and the homotopy, about half).
"""

import math
import os
import re
import struct
import subprocess
import sys

import pytest
from pydrake.geometry import Meshcat, MeshcatParams

from dgmc_drake.cli import TUTORIALS_DIR, tutorials
from dgmc_drake.optimization import RESIMULATION_TOLERANCE
from dgmc_drake.programs import boat_wind
from dgmc_drake.tutorials.make_data import TUNNEL_SETTINGS
from dgmc_drake.viz.interactive import Controls

TUTORIALS = sorted(TUTORIALS_DIR.glob("[0-9]*_*.py"))
TAIL = 3000  # characters of a tutorial's stdout shown when a check fails

F = r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?"
"""A printed number: 3, 0.375, +0.870, -11.849, 1.6e-05."""
LIST = rf"{F}(?:, {F})*"
"""A printed comma-separated list of numbers: 8.55, 7.98, 7.84."""

ROUNDING = 1.05
"""Slack on an upper bound compared with a value printed to two significant digits (1.0e-06 for 9.96e-07)."""
SNOPT_SUCCESS = {1}
"""The SNOPT infos the tutorials count as a solution: `solve`'s success is SNOPT info 1 ("optimality
conditions satisfied", `dgmc_drake.optimization.solvers._status`), and the tutorials assert success."""
CANYON_COST_TOLERANCE = 1e-3
"""Tutorial 4 asserts the re-solved canyon cost within 0.1 % of the stored one ("the optimum moved")."""
MPC_MISS_M, MPC_CLEARANCE_OF_D_S = 0.2, 0.8
"""Tutorial 4's claims for the MPC at the benchmark's gust: goal miss < 0.2 m, clearance ≥ 0.8 d_s."""
VISIBLE_AREA_M2 = 21.1
"""What the sensor of radius 3 m sees from (5, 10) in the coverage scene: the disk less the shadow of the
block 1 m away, 21.11 m² by 200,000 rays cast with shapely (the polygon's chords take a little off)."""
PLANNING_MARGIN_M = 0.05
"""The clearance margin of tutorials 6 and 7 (their MARGIN)."""
SEARCH_HORIZON_S = 80.0
"""Tutorial 7's target-search horizon."""


def match(pattern, stdout):
    """The groups (strings; None for an optional group that did not take part) of the first match of
    ``pattern`` in ``stdout``; an AssertionError naming the pattern when there is none (the test adds the
    tutorial's name and the stdout's tail to every failed check)."""
    found = re.search(pattern, stdout)
    assert found is not None, f"did not print /{pattern}/"
    return found.groups()


def number(pattern, stdout):
    """The numbers ``pattern``'s groups capture in the first line it matches: one float for one group,
    else a tuple (None for a group that did not take part). Fails when no line matches."""
    values = tuple(None if group is None else float(group) for group in match(pattern, stdout))
    return values[0] if len(values) == 1 else values


def numbers(pattern, stdout):
    """Every number in the text that ``pattern``'s one group captures ("8.55, 7.98", "[3, 0, 3]",
    "1 → 0.75 → 0"), as a list of floats."""
    (text,) = match(pattern, stdout)
    return [float(value) for value in re.findall(F, text)]


def every(pattern, stdout):
    """The numbers of every line ``pattern`` matches, a tuple of floats per line; fails when none does."""
    match(pattern, stdout)
    return [tuple(float(group) for group in found.groups()) for found in re.finditer(pattern, stdout)]


def check_lie_groups(out):
    ratios = numbers(rf"halving ξ divides \|exp − cay\| by ({LIST}) \(third order: 8\)", out)
    assert len(ratios) >= 2 and all(abs(r - 8) < 2 for r in ratios), f"third order: every ratio 8 ± 2, got {ratios}"
    assert abs(ratios[-1] - 8) < 0.2, f"at the smallest ξ the ratio must be 8 ± 0.2, got {ratios[-1]}"
    match(r"exp\(ξ\) in SE\(3\): True; cay\(ξ\) in SE\(3\): True", out)
    match(r"lie groups: exp and cay agree to third order", out)


def check_integrators(out):
    ours, rk4 = number(rf"energy drift: variational ({F}), RK4 ({F}) \(per 1000 s, h = 0\.2 s\)", out)
    assert abs(rk4) > 100 * abs(ours), f"RK4's energy drift {rk4} must be 100x the variational one's {ours}"
    momentum, orthogonality = number(rf"variational +h = .*momentum error ({F}), \|RᵀR − I\| ({F})", out)
    assert momentum < 1e-9 and orthogonality < 1e-12, f"momentum error {momentum}, |RᵀR − I| {orthogonality}"
    match(r"integrators: runs drawn: 2; the variational integrator conserved momentum", out)


def check_dmoc(out):
    info, error = number(rf"SO\(3\), N = 32: SNOPT info (\d+):.* to the goal within ({F})", out)
    assert info in SNOPT_SUCCESS, f"SNOPT info {info:g} on the reorientation, success is {SNOPT_SUCCESS}"
    assert error <= ROUNDING * RESIMULATION_TOLERANCE, f"the reorientation re-simulates {error} from its goal"
    ratios = numbers(rf"refinement: the cost changes shrink by ({LIST}) per doubling of N \(second order: 4\)", out)
    assert ratios and all(abs(r - 4) < 1 for r in ratios), f"second order in N: every ratio 4 ± 1, got {ratios}"
    info, thrust, miss = number(
        rf"boat, N = 16: SNOPT info (\d+):.* largest thrust ({F}) N, re-simulated goal error ({F})", out
    )
    assert info in SNOPT_SUCCESS, f"SNOPT info {info:g} on the boat, success is {SNOPT_SUCCESS}"
    assert thrust <= boat_wind.THRUST_LIMIT + 0.005, f"largest thrust {thrust} N > {boat_wind.THRUST_LIMIT} N"
    assert miss <= ROUNDING * RESIMULATION_TOLERANCE, f"the boat re-simulates {miss} m from its goal"
    match(r"dmoc: reorientation re-solved 2 times, the boat 2 times", out)  # the scripted re-solves


def check_helicopter_canyon(out):
    # Part 1. The first flight check line is the canyon's; it states the goal tolerance and d_s.
    goal_tolerance, d_s = number(
        rf"re-simulated goal error {F} \(≤ ({F})\), clearance along the path {F} m \(≥ d_s = ({F}) m", out
    )
    cost, stored, miss, clearance = number(
        rf"canyon: cost ({F}) \(stored ({F})\), goal error ({F}), clearance ({F}) m", out
    )
    assert math.isfinite(cost) and cost > 0 and stored > 0, (cost, stored)
    assert abs(cost - stored) <= CANYON_COST_TOLERANCE * stored, (
        f"canyon cost {cost}, stored {stored}: the optimum moved"
    )
    assert miss <= ROUNDING * goal_tolerance and clearance >= d_s - 1e-4, f"goal error {miss}, clearance {clearance} m"
    # Part 2: the tunnel's continuation λ = 1 → ... → 0, and the stages the scripted slider showed.
    count, iterations, miss, clearance = number(
        rf"homotopy: (\d+) stages λ = [^,]+, (\d+) iterations in all; the last stage ends ({F}) from the goal at rest, "
        rf"({F}) m from the real obstacles",
        out,
    )
    lams = numbers(r"homotopy: \d+ stages λ = ([^,]+), \d+ iterations in all", out)
    assert count >= 2 and len(lams) == count, f"{count:g} stages, λ = {lams}"
    assert lams[0] == 1 and lams[-1] == 0 and all(a > b for a, b in zip(lams, lams[1:])), f"λ = {lams}"
    assert iterations >= 1, f"{iterations:g} iterations in all"
    assert miss <= ROUNDING * RESIMULATION_TOLERANCE, f"the car's last stage ends {miss} from the goal"
    assert clearance >= TUNNEL_SETTINGS["safety_distance"] - 1e-4, f"{clearance} m from the real obstacles"
    replayed = number(r"homotopy replayed over (\d+) stages, stages shown \[[\d, ]*\]", out)
    shown = numbers(r"homotopy replayed over \d+ stages, stages shown \[([\d, ]*)\]", out)
    # the stage slider starts at the last stage (λ = 0); the script shows stage 0, then the last again
    assert replayed == count and shown == [count - 1, 0, count - 1], f"{replayed:g} stages, shown {shown}"
    # Part 3: the canyon's stored chain, from inside the mountain (λ = 1) to d_s clear of it (λ = 0).
    count = number(r"canyon homotopy: (\d+) stages replayed, shown \[[\d, ]*\]", out)
    shown = numbers(r"canyon homotopy: \d+ stages replayed, shown \[([\d, ]*)\]", out)
    assert count >= 2 and shown == [0, count - 1], f"{count:g} stages, shown {shown}"  # slider at 0, script: the last
    stages = {int(k): (lam, gap) for k, lam, gap in every(rf"canyon stage (\d+): λ = ({F}), clearance ({F}) m", out)}
    assert stages[0][0] == 1 and stages[0][1] < 0, f"stage 0 (λ, clearance) {stages[0]}: not inside the mountain"
    last = stages[int(count) - 1]
    assert last[0] == 0 and last[1] >= d_s - 5e-4, f"the last stage (λ, clearance) {last}: not d_s = {d_s} m clear"
    # Part 4: the benchmark's gust. Flown open loop the plan is lost or hits the terrain; the MPC keeps it.
    flown = rf"(?:lost \(tumbling\)|goal miss ({F}) m), clearance along the path ({F}) m"
    miss, clearance = number(rf"  open loop: {flown}", out)
    assert miss is None or clearance < 0, f"open loop survived the gust: miss {miss} m, clearance {clearance} m"
    miss, clearance = number(rf"  MPC: {flown}", out)
    assert miss is not None and miss < MPC_MISS_M, f"MPC goal miss {miss} m, not < {MPC_MISS_M} m"
    assert clearance >= MPC_CLEARANCE_OF_D_S * d_s - 5e-4, f"MPC clearance {clearance} m < {MPC_CLEARANCE_OF_D_S} d_s"


def check_nonholonomic(out):
    for name in ("car", "snakeboard"):
        ratio, relative = number(
            rf"{name}: halving h divides our error by ({F}) \(second order: 4\); at h = {F} our error is ({F})x RK2's",
            out,
        )
        assert abs(ratio - 4) < 1, f"{name}: second order, the ratio must be 4 ± 1, got {ratio}"
        assert relative < 2, f"{name}: our error is {relative}x RK2's, not within a factor 2"
    match(r"nonholonomic: .* gaits solved and re-simulated onto their goals: 2", out)


def check_roadmaps(out):
    first, best, iterations = number(rf"roadmap: best cost ({F}) at the first path, ({F}) after (\d+) iterations", out)
    assert 0 < best <= first and iterations >= 1, f"anytime: the best cost {first} → {best} must never rise"
    for error, clearance in every(rf"best path: path found; .* re-simulation ({F}), clearance ({F}) m", out):
        assert error < 1e-6 and clearance >= PLANNING_MARGIN_M - 5e-4, f"re-simulation {error}, clearance {clearance} m"
    again, overall = number(
        rf"roadmaps: first path at cost ({F}); best ({F}); best paths re-checked after growing: 2", out
    )
    assert again == first and 0 < overall <= best, f"first {again}, best {overall} (after growing from {best})"


def check_coverage_search(out):
    area, disk, raster = number(
        rf"visibility from \[5\.0, 10\.0\]: ({F}) m² of the disk's ({F}) m² \(raster ({F}) m²\)", out
    )
    assert abs(disk - math.pi * 3.0**2) < 0.005, f"the sensor disk of radius 3 m: {disk} m²"
    assert abs(area - raster) < 0.01 * raster, (
        f"the visible region {area} m² is not within 1 % of the raster {raster} m²"
    )
    assert abs(area - VISIBLE_AREA_M2) < 0.01 * VISIBLE_AREA_M2, (
        f"visible {area} m², expected {VISIBLE_AREA_M2} m² ± 1 %"
    )
    assert area < 0.8 * disk, f"the block 1 m away must hide part of the disk: {area} of {disk} m²"
    free = number(rf"covered {F} m² of ({F}) m² free", out)
    covered, mission = number(rf"coverage: ({F}) m² in ({F}) s \(horizon 40 s\)", out)
    assert 0 < covered <= free and 0 < mission <= 40.0 + 0.05, f"covered {covered} m² of {free} in {mission} s"
    probability, by = number(rf"search: probability of detection ({F}) by t = ({F}) s, re-checked from the paths", out)
    assert 0 < probability <= 1 and 0 < by <= SEARCH_HORIZON_S, f"probability {probability} by t = {by} s"
    match(r"coverage and search: trees regrown 3 times for coverage, 2 searches re-checked", out)


# Each tutorial's checker of its stdout, and the plots it writes.
EXPECTED = {
    "01_lie_groups": (check_lie_groups, []),
    "02_integrators": (check_integrators, []),
    "03_dmoc": (check_dmoc, ["03_boat.png"]),
    "04_helicopter_canyon": (check_helicopter_canyon, ["04_canyon.png"]),
    "05_nonholonomic": (check_nonholonomic, []),
    "06_roadmaps": (check_roadmaps, ["06_roadmap_cost.png"]),
    "07_coverage_search": (check_coverage_search, ["07_coverage_search.png"]),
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
    assert done.returncode == 0, done.stdout[-TAIL:] + done.stderr[-TAIL:]
    assert "short run: the interactive loop ran" in done.stdout
    check, plots = EXPECTED[path.stem]
    try:
        check(done.stdout)
    except AssertionError as error:
        pytest.fail(f"{path.name}: {error}\nits stdout ends:\n{done.stdout[-TAIL:]}")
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
