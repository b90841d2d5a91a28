"""Meshcat in a real browser: headless Chromium renders a program's `--html` replay from a file and a
live Meshcat page, and the screenshots must show the scene (not a blank canvas): pixels of the
obstacle and path colours are counted.

Chromium is Debian's ``chromium``. `.ci/run` installs it when missing and sets DGMC_REQUIRE_BROWSER=1,
so in CI a missing browser fails these tests. Elsewhere, without a browser, they are skipped with that
reason. Screenshots are kept in ``test-artifacts/`` (or $DGMC_ARTIFACTS).
"""

import os
import shutil
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest

from dgmc_drake.cli import main

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parent.parent
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-swiftshader",
    "--window-size=1200,800",
    "--hide-scrollbars",
]


def chromium():
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        message = "headless Chromium (Debian's chromium) is not installed"
        if os.environ.get("DGMC_REQUIRE_BROWSER"):
            pytest.fail(message + ", and DGMC_REQUIRE_BROWSER is set (CI installs it)")
        pytest.skip(message)
    return path


def artifacts():
    folder = Path(os.environ.get("DGMC_ARTIFACTS", ROOT / "test-artifacts"))
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def screenshot(url, out, tmp_path, budget_ms=12000):
    """Loads ``url`` in headless Chromium and writes a PNG screenshot to ``out``; returns its pixels (RGB floats)."""
    import matplotlib.image

    browser = chromium()
    if out.exists():
        out.unlink()
    log = tmp_path / f"chromium-{out.stem}.log"
    outcomes = []
    for attempt in range(3):
        # The screenshot is taken after a real-time budget (--timeout). With --virtual-time-budget
        # instead, Chromium rendered and then hung without writing it in 2 of 8 runs (0 of 8 this
        # way, measured); each attempt still gets a fresh profile and a hard limit, and a hung one is
        # killed with its helper processes (its own session) before the next.
        profile = tmp_path / f"profile-{out.stem}-{attempt}"
        command = [browser, *FLAGS, f"--user-data-dir={profile}", f"--timeout={budget_ms}", f"--screenshot={out}", url]
        with open(log, "a") as stream:  # not pipes: Chromium's helper processes can hold them open
            process = subprocess.Popen(
                command, stdout=stream, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True
            )
            try:
                outcomes.append(f"exit {process.wait(timeout=90)}")
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
                outcomes.append("hung, killed after 90 s")
        if out.is_file():
            break
    assert out.is_file(), f"Chromium wrote no screenshot ({'; '.join(outcomes)}): {log.read_text()[-2000:]}"
    return matplotlib.image.imread(out)[..., :3]


def near(pixels, colour, tolerance):
    return int((np.abs(pixels - np.asarray(colour)).max(axis=-1) < tolerance).sum())


def test_canyon_replay_renders_from_a_file(tmp_path):
    """The main job's `--html` replay, opened from disk: terrain and flight path on screen."""
    html = tmp_path / "canyon.html"
    assert main(["run", "helicopter-canyon", "--html", str(html), "--out", str(tmp_path / "canyon.json")]) == 0
    out = artifacts() / "canyon.png"
    pixels = screenshot(html.as_uri(), out, tmp_path)
    assert pixels.std() > 0.05  # not a blank canvas
    r, g, b = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    terrain = int(((r - b > 0.08) & (g - b > 0.03)).sum())  # brown: Meshcat's grey background has r ≈ g ≈ b
    assert terrain > 0.15 * r.size, f"terrain colour on {terrain} pixels only"
    assert near(pixels, (0.1, 0.3, 0.9), 0.15) > 30  # the path's blue line


def test_roadmap_replay_renders_from_a_file(tmp_path):
    """`helicopter-urban --html`: the city, the roadmap's orange tree and the best path in blue."""
    html = tmp_path / "urban.html"
    assert (
        main(
            [
                "run",
                "helicopter-urban",
                "--max-iterations",
                "20000",
                "--cost-target",
                "1e9",
                "--seed",
                "2",
                "--html",
                str(html),
                "--out",
                str(tmp_path / "urban.json"),
            ]
        )
        == 0
    )
    out = artifacts() / "roadmap.png"
    pixels = screenshot(html.as_uri(), out, tmp_path)
    assert pixels.std() > 0.05
    assert near(pixels, (1.0, 0.55, 0.0), 0.2) > 200, "the roadmap's orange edges are missing"
    r, g, b = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    blue = int(((b - r > 0.25) & (b - g > 0.2)).sum())  # the shaded tube of the best path
    assert blue > 300, f"the best path's blue tube covers {blue} pixels only"


def test_live_meshcat_page_renders(tmp_path):
    """A live Meshcat server (Drake's, on localhost): the tunnel scene and a path drawn into it, then
    the page loaded in the browser."""
    from dgmc_drake.geometry import load_scene
    from dgmc_drake.viz.meshcat_draw import start_meshcat
    from dgmc_drake.viz.scene_draw import draw_path, draw_scene

    scene = load_scene("tunnel")
    meshcat = start_meshcat()
    draw_scene(meshcat, scene)
    g = np.array([[[1, 0, x], [0, 1, 0.9 * np.sin(x)], [0, 0, 1.0]] for x in np.linspace(0.5, 11.5, 60)])
    draw_path(meshcat, "/test/path", g, planar=True, plane_height=0.1, color=(1.0, 0.0, 1.0, 1.0), width=4.0)
    out = artifacts() / "tunnel_live.png"
    # A live page receives the scene over its websocket after loading; on a loaded machine that can take
    # longer than the first budget (measured once in CI: the grid drawn, the disks not yet). A page that
    # never shows the scene fails all three.
    for budget_ms in (12000, 20000, 30000):
        pixels = screenshot(meshcat.web_url(), out, tmp_path, budget_ms=budget_ms)
        if near(pixels, (0.75, 0.3, 0.25), 0.2) > 200:
            break
    assert pixels.std() > 0.05
    assert near(pixels, (0.75, 0.3, 0.25), 0.2) > 200  # the red-brown disks
    assert near(pixels, (1.0, 0.0, 1.0), 0.25) > 20  # the magenta path


def test_car_replay_shows_the_car_model(tmp_path):
    """`car-tunnel --html`: the car drawn from its visual model (`dgmc_drake.viz.vehicle_geometry`), its
    yellow body and, round it, its black wheels (the collision box alone has no black)."""
    html = tmp_path / "tunnel.html"
    assert main(["run", "car-tunnel", "--html", str(html), "--out", str(tmp_path / "tunnel.json")]) == 0
    out = artifacts() / "car_tunnel.png"
    pixels = screenshot(html.as_uri(), out, tmp_path)
    r, g, b = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    rows, columns = np.nonzero((r > 0.6) & (g > 0.5) & (b < 0.35))
    assert len(rows) > 20, f"the car's yellow body covers {len(rows)} pixels only"
    box = pixels[rows.min() - 15 : rows.max() + 16, columns.min() - 15 : columns.max() + 16]
    wheels = int((box.max(axis=-1) < 0.15).sum())
    assert wheels > 20, f"{wheels} black wheel pixels round the car's body"
