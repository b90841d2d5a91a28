"""The `dgmc` command: list, run, bench, unknown names, exit codes, and the result file it writes."""

import base64
import importlib.metadata
import json
import re
import subprocess
import sys

import numpy as np

from dgmc_drake import results
from dgmc_drake.cli import main


def dgmc(*arguments):
    return subprocess.run(
        [sys.executable, "-m", "dgmc_drake.cli", *arguments], capture_output=True, text=True, timeout=300
    )


def test_console_script_is_installed():
    scripts = {entry.name: entry.value for entry in importlib.metadata.entry_points(group="console_scripts")}
    assert scripts.get("dgmc") == "dgmc_drake.cli:main"


def test_list_shows_programs_with_descriptions():
    done = dgmc("list")
    assert done.returncode == 0
    assert re.search(r"interpolate +\[run\] +geodesic", done.stdout) and "Sec. 2.9.1" in done.stdout
    assert "lie-maps" in done.stdout and "[bench]" in done.stdout


def test_unknown_names_exit_2_with_the_known_names():
    done = dgmc("run", "nonexistent")
    assert done.returncode == 2
    listing = done.stderr.split("unknown program 'nonexistent'; known programs: ")[1].strip().split(", ")
    assert {"interpolate", "so3-reorientation", "boat-wind"} <= set(listing) and listing == sorted(listing)
    done = dgmc("tutorial", "nonexistent")
    assert done.returncode == 2 and "unknown tutorial 'nonexistent'" in done.stderr
    done = dgmc("run", "lie-maps")
    assert done.returncode == 2 and "has no run; programs with one: " in done.stderr
    assert "interpolate" in done.stderr.split("programs with one: ")[1]
    done = dgmc("run", "integrators")
    assert done.returncode == 2 and "program 'integrators' has no run" in done.stderr


def test_options_a_program_does_not_take_are_refused(capsys):
    done = dgmc("run", "interpolate", "--solver", "snopt")
    assert done.returncode == 2 and "unrecognized arguments: --solver snopt" in done.stderr
    done = dgmc("run", "interpolate", "--N", "0")
    assert done.returncode == 2 and "expected a positive integer, got 0" in done.stderr


def test_run_writes_a_contract_result(tmp_path):
    out, html = tmp_path / "result.json", tmp_path / "replay.html"
    code = main(
        ["run", "interpolate", "--group", "se3", "--N", "12", "--map", "cay", "--out", str(out), "--html", str(html)]
    )
    assert code == 0
    record = results.read_result(out)
    assert record["program"] == "interpolate" and record["success"] is True
    assert record["group"] == "SE3" and record["map"] == "cay" and record["N"] == 12
    assert np.array(record["configurations"]).shape == (13, 4, 4)
    assert np.array(record["velocities"]).shape == (12, 6)
    assert record["max_constraint_violation"] < 1e-9
    page = html.read_text()
    # StaticHtml embeds each Meshcat command as base64 msgpack; the trajectory's paths are inside.
    commands = b"".join(base64.b64decode(chunk) for chunk in re.findall(r"octet-binary;base64,([A-Za-z0-9+/=]+)", page))
    assert page.startswith("<!DOCTYPE html>")
    assert b"/interpolation/line" in commands and b"/interpolation/axis_2" in commands


def test_bench_quick_writes_json(tmp_path):
    out = tmp_path / "bench.json"
    assert main(["bench", "lie-maps", "--quick", "--out", str(out)]) == 0
    table = json.loads(out.read_text())
    assert table["quick"] is True
    assert {row["group"] for row in table["rows"]} == {"SO3", "SE2", "SE3"}
    assert all(row["closed_form_s"] > 0 and row["generic_s"] > 0 for row in table["rows"])


def test_integrators_bench_quick(tmp_path):
    out = tmp_path / "integrators.json"
    assert main(["bench", "integrators", "--quick", "--out", str(out), "--plots", str(tmp_path / "plots")]) == 0
    table = json.loads(out.read_text())
    rigid = {row["method"]: row for row in table["rigid_body"]["rows"]}
    assert set(rigid) == {"variational-cay", "variational-exp", "rk2", "rk4"}
    # Structure, even over 20 s: the variational integrators keep R orthogonal and the momentum exact.
    for method in ("variational-cay", "variational-exp"):
        assert rigid[method]["orthogonality_error"] < 1e-13 and rigid[method]["momentum_error"] < 1e-11
    assert rigid["rk4"]["orthogonality_error"] > 1e-9
    for vehicle in ("car", "snakeboard"):
        rows = table["work_precision"][vehicle]
        assert {row["method"] for row in rows} == {"variational", "rk2", "rk4"}
        assert all(np.isfinite(row["mean_position_error"]) and row["mean_wall_time_s"] > 0 for row in rows)
    assert (tmp_path / "integrators.png").read_bytes().startswith(b"\x89PNG")
    from png_check import assert_plot_png

    assert_plot_png(tmp_path / "plots" / "integrators.png")
    assert table["plots"] == [str(tmp_path / "plots" / "integrators.png")]
