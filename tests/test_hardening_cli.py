"""Hardening of the command's own checks and the environment it reads: outputs that would replace an
input or each other, Meshcat hosts this machine cannot listen on, the tutorials' settings, the library
cache, and magnitudes given to the vehicles and DMOC through the Python API. Each case is refused in
one line before any work starts."""

import numpy as np
import pytest

from dgmc_drake import cli
from dgmc_drake.geometry.scene import scenes_folder
from dgmc_drake.lie import SO3
from dgmc_drake.limits import MAX_MAGNITUDE


@pytest.fixture
def forbid_run(monkeypatch):
    """so3-reorientation's and bugtrap's runs fail the test if they start: a refusal comes first."""
    from dgmc_drake.programs import bugtrap, so3_reorientation

    for module in (so3_reorientation, bugtrap):
        monkeypatch.setattr(module, "run", lambda options: pytest.fail("the run started"))


def refused(capsys, argv, *fragments):
    assert cli.main(argv) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "Traceback" not in error, error
    for fragment in fragments:
        assert fragment in error, error
    return error


def test_an_output_may_not_replace_an_input_file(tmp_path, capsys, forbid_run):
    scene = tmp_path / "s.yaml"
    scene.write_text((scenes_folder() / "bugtrap.yaml").read_text())
    before = scene.read_bytes()
    refused(
        capsys, ["run", "bugtrap", "--scene", str(scene), "--out", str(scene)], "the same file as --scene (an input)"
    )
    assert scene.read_bytes() == before


def test_the_failed_run_file_may_not_be_another_output(tmp_path, capsys, forbid_run):
    out = tmp_path / "o.json"
    out.write_text("{}")
    refused(
        capsys,
        ["run", "so3-reorientation", "--out", str(out), "--html", str(tmp_path / "o.failed.json")],
        "the failed-run file",
        "the same file as --html",
    )
    (tmp_path / "o.failed.json").mkdir()  # a folder where the failed result would go: refused up front
    refused(capsys, ["run", "so3-reorientation", "--out", str(out)], "the failed-run file", "is a directory")
    from dgmc_drake.programs import so3_reorientation

    parser = cli._program_parser("run", "so3-reorientation", so3_reorientation)  # --overwrite-failed: no file beside
    cli._check_outputs("run", "so3-reorientation", parser.parse_args(["--out", str(out), "--overwrite-failed"]))


def test_outputs_may_not_be_the_plots_folder_or_its_figures(tmp_path, capsys, forbid_run):
    plots = tmp_path / "figures"
    refused(capsys, ["run", "so3-reorientation", "--out", str(plots), "--plots", str(plots)], "is the --plots folder")
    assert not plots.exists()
    plots.mkdir()
    refused(
        capsys,
        ["run", "so3-reorientation", "--out", str(plots / "so3_reorientation_trajectory.png"), "--plots", str(plots)],
        "is a figure --plots writes",
    )


@pytest.mark.parametrize(
    "host, message",
    [
        ("999.1.1.1", "does not resolve"),
        ("nonexistent.invalid", "does not resolve"),
        ("192.0.2.1", "this machine cannot listen on '192.0.2.1'"),  # TEST-NET-1: never an address of this machine
    ],
)
def test_a_meshcat_host_this_machine_cannot_listen_on_is_refused_before_the_run(
    monkeypatch, capsys, forbid_run, host, message
):
    monkeypatch.setenv("DGMC_MESHCAT_HOST", host)
    refused(capsys, ["run", "so3-reorientation", "--meshcat"], "DGMC_MESHCAT_HOST", message)
    refused(capsys, ["run", "so3-reorientation", "--html", "replay.html"], "DGMC_MESHCAT_HOST", message)


def test_the_meshcat_hosts_of_this_machine_are_accepted(monkeypatch):
    from dgmc_drake.viz.meshcat_draw import meshcat_host

    for host in ("localhost", "127.0.0.1", "0.0.0.0", "*"):
        monkeypatch.setenv("DGMC_MESHCAT_HOST", host)
        assert meshcat_host() == host


def test_a_tutorial_refuses_bad_settings_before_it_starts(monkeypatch, capsys, tmp_path):
    import runpy

    monkeypatch.setattr(runpy, "run_path", lambda *a, **k: pytest.fail("the tutorial started"))
    monkeypatch.setenv("DGMC_MESHCAT_HOST", "a b")
    refused(capsys, ["tutorial", "lie-groups"], "tutorial lie-groups: DGMC_MESHCAT_HOST")
    monkeypatch.delenv("DGMC_MESHCAT_HOST")
    afile = tmp_path / "f"
    afile.write_text("x")
    monkeypatch.setenv("DGMC_TUTORIAL_PLOTS", str(afile))
    refused(capsys, ["tutorial", "dmoc"], "DGMC_TUTORIAL_PLOTS", "is not a folder")


def test_a_library_cache_that_cannot_be_a_folder_is_refused_before_building(monkeypatch, tmp_path):
    from dgmc_drake.planning import libraries, primitives
    from dgmc_drake.planning.models import PointMassModel

    afile = tmp_path / "cache"
    afile.write_text("x")
    monkeypatch.setenv("DGMC_CACHE_DIR", str(afile))
    monkeypatch.setattr(primitives, "build_library", lambda *a, **k: pytest.fail("built"))
    monkeypatch.setattr(libraries, "build_library", lambda *a, **k: pytest.fail("built"))
    with pytest.raises(ValueError, match=r"DGMC_CACHE_DIR: cannot keep primitive libraries in .* \(Not a directory\)"):
        libraries.standard_library(PointMassModel(), progress=False, rebuild=True)


def test_vehicle_steps_refuse_states_and_controls_beyond_the_magnitude_limit():
    from dgmc_drake.vehicles import PointMass, RigidBody

    body = RigidBody(h=0.1)
    rest = np.concatenate([np.eye(3).ravel(), np.zeros(3)])
    with pytest.raises(ValueError, match=r"control must have entries of magnitude at most 1e\+06, got 1e\+07"):
        body.step(rest, [1e7, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"state must have entries of magnitude at most"):
        body.step(np.concatenate([np.eye(3).ravel(), [1e7, 0.0, 0.0]]), [0.0, 0.0, 0.0])
    mass = PointMass()  # a control of 1e160 used to give a state that had not moved, without an error
    with pytest.raises(ValueError, match=r"control must have entries of magnitude at most"):
        mass.step(np.r_[np.eye(3).ravel(), 0.0, 0.0], [1e160, 0.0])
    assert np.all(np.isfinite(mass.step(np.r_[np.eye(3).ravel(), 0.0, 0.0], [MAX_MAGNITUDE, 0.0])))


def test_huge_integers_and_free_durations_name_the_argument():
    from dgmc_drake.optimization import DmocProblem
    from dgmc_drake.vehicles import RigidBody

    with pytest.raises(ValueError, match=r"h must be a positive finite number, got 1000000"):
        RigidBody(h=10**400)
    rest = (SO3.identity(), np.zeros(3))
    with pytest.raises(ValueError, match=r"duration T_max must be at most 1e\+06"):
        DmocProblem(RigidBody(h=0.1), 8, rest, rest, duration=(1.0, 1e300))
    with pytest.raises(ValueError, match=r"duration T_min must be a positive finite number"):
        DmocProblem(RigidBody(h=0.1), 8, rest, rest, duration=(-1.0, 2.0))


def test_a_vanishing_time_step_is_refused_in_one_line(capsys):
    from dgmc_drake.limits import MIN_TIME_STEP
    from dgmc_drake.vehicles import RigidBody

    with pytest.raises(ValueError, match=r"h must be at least 1e-06 s, got 1e-07"):
        RigidBody(h=MIN_TIME_STEP / 10)
    error = refused(
        capsys, ["run", "so3-reorientation", "--N", "8", "--duration", "1e-300"], "h must be at least 1e-06 s"
    )
    assert "RuntimeWarning" not in error


def test_a_goal_outside_the_scene_bounds_is_refused_before_planning(tmp_path, capsys):
    import yaml

    data = yaml.safe_load((scenes_folder() / "bugtrap.yaml").read_text())
    data["goal"]["position"] = [30.0, 30.0]
    scene = tmp_path / "far.yaml"
    scene.write_text(yaml.safe_dump(data))
    assert cli.main(["run", "bugtrap", "--scene", str(scene), "--max-iterations", "50"]) == 2
    error = capsys.readouterr().err  # after the library's progress line, one line
    assert (
        error.splitlines()[-1]
        == "dgmc: run bugtrap: the goal's position [30.0, 30.0] is outside the bounds [0.0, 0.0] to [20.0, 20.0]"
    )


def test_a_file_name_with_a_nul_character_is_refused(capsys, forbid_run):
    refused(capsys, ["run", "so3-reorientation", "--out", "a\0b.json"], "--out", "holds a NUL character")
