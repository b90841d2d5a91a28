"""Files are written only where asked and read only after checks: output paths, atomic writes, the
result file's format version and field types, stored tutorial data, primitive libraries on load, and
what the `dgmc` command does with each (one line, exit 2, nothing lost, no traceback)."""

import errno
import json
import os
import shutil
import stat
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from dgmc_drake import cli, limits, results
from dgmc_drake.cli import main
from dgmc_drake.planning import CarModel, HelicopterModel, PointMassModel, PrimitiveLibrary
from dgmc_drake.planning.libraries import FOLDER as LIBRARIES
from dgmc_drake.programs import so3_reorientation

SECRET = "SECRET-5f2c"  # put in files; no error message may show it


def record(success=True, **changes):
    """A small but complete result record."""
    return (
        {key: None for key in results.RESULT_KEYS}
        | {
            "program": "so3-reorientation",
            "success": success,
            "status": "ok" if success else "failed",
            "N": 2,
            "time": [0.0, 0.5, 1.0],
            "configurations": np.tile(np.eye(3), (3, 1, 1)),
            "controls": np.zeros((2, 3)),
            "cost": 1.5,
            "parameters": {"inertia": [1, 2, 3]},
        }
        | changes
    )


def one_line_error(error):
    text = str(error)
    assert "\n" not in text and SECRET not in text, text
    return text


# ------------------------------------------------------------------------------ output paths, writing
@pytest.fixture
def odd_paths(tmp_path):
    """{name: path} of things that are not writable regular files, and a file each must leave alone."""
    target = tmp_path / "target.json"
    target.write_text("precious\n")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    readonly = tmp_path / "readonly.json"
    readonly.write_text("precious\n")
    readonly.chmod(0o444)
    folder = tmp_path / "folder.json"
    folder.mkdir()
    return {
        "symbolic link": link,
        "FIFO": fifo,
        "read-only": readonly,
        "directory": folder,
        "does not exist": tmp_path / "missing" / "x.json",
    }


def test_atomic_writes_refuse_what_is_not_a_writable_regular_file(odd_paths, tmp_path):
    for reason, path in odd_paths.items():
        if reason == "does not exist":
            continue
        before = os.lstat(path)
        with pytest.raises(results.FileError) as caught:
            results.write_bytes_atomic(path, b"new\n", field="--out")
        assert reason.split()[-1] in one_line_error(caught.value) and str(path) in str(caught.value)
        after = os.lstat(path)
        assert stat.S_IFMT(after.st_mode) == stat.S_IFMT(before.st_mode) and after.st_ino == before.st_ino
    assert (tmp_path / "target.json").read_text() == "precious\n" == (tmp_path / "readonly.json").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "fifo.json",
        "folder.json",
        "link.json",
        "readonly.json",
        "target.json",
    ]
    # a device is refused by the check (never written to here: as root it would be replaced)
    with pytest.raises(results.FileError, match="character device"):
        results.check_output_path(os.devnull, "--out")
    for empty in ("", "  "):
        with pytest.raises(results.FileError, match="the file name is empty"):
            results.check_output_path(empty, "--out")
    with pytest.raises(results.FileError, match="names a folder"):
        results.check_output_path(str(tmp_path) + "/", "--out")


def test_the_folder_must_exist_for_the_check_and_is_created_by_the_library_writer(tmp_path):
    path = tmp_path / "new" / "deeper" / "x.json"
    with pytest.raises(results.FileError, match="its folder .* does not exist"):
        results.check_output_path(path, "--out")
    with pytest.raises(results.FileError, match="does not exist"):
        results.write_bytes_atomic(path, b"x", parents=False)
    results.write_bytes_atomic(path, b"x")  # the API keeps creating the folder, as before
    assert path.read_bytes() == b"x"


def test_an_existing_file_keeps_its_mode(tmp_path):
    for mode in (0o600, 0o640, 0o664):
        path = tmp_path / f"mode{mode:o}.json"
        path.write_text("old")
        path.chmod(mode)
        results.write_result(path, record())
        assert stat.S_IMODE(path.stat().st_mode) == mode
    fresh = tmp_path / "fresh.json"
    results.write_result(fresh, record())
    assert stat.S_IMODE(fresh.stat().st_mode) == 0o666 & ~results._UMASK


def test_a_failing_write_is_one_line_and_leaves_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "result.json"
    results.write_result(path, record())
    before = path.read_bytes()

    def full(_):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(results.FileError, match="could not write it .No space left on device.") as caught:
        results.write_result(path, record(cost=2.0), field="--out")
    one_line_error(caught.value)
    assert path.read_bytes() == before and os.listdir(tmp_path) == ["result.json"]


# ------------------------------------------------------------------------------ reading result files
def test_results_carry_a_format_version_and_old_files_read_as_version_1(tmp_path):
    path = tmp_path / "r.json"
    results.write_result(path, record() | {"format_version": 7})  # the writer's version wins
    data = json.loads(path.read_text())
    assert data["format_version"] == results.FORMAT_VERSION == 1 and list(data)[0] == "format_version"
    assert results.read_result(path)["success"] is True
    del data["format_version"]
    path.write_text(json.dumps(data))
    assert results.read_result(path)["N"] == 2


BAD_FIELDS = [
    ({"format_version": 99}, "format_version: unsupported"),
    ({"format_version": "1"}, "format_version: unsupported"),
    ({"format_version": True}, "format_version: unsupported"),
    ({"success": SECRET}, "success: expected true or false, found a string"),
    ({"success": "false"}, "success: expected true or false, found a string"),
    ({"success": None}, "success: expected true or false, found null"),
    ({"N": "30"}, "N: expected a non-negative integer or null, found a string"),
    ({"N": 2.5}, "N: expected a non-negative integer or null, found a number"),
    ({"N": -1}, "N: expected a non-negative integer"),
    ({"iterations": [1]}, "iterations: expected a non-negative integer or null, found a list"),
    ({"solve_time_s": -1.0}, "solve_time_s: expected a non-negative number"),
    ({"cost": SECRET}, "cost: expected a number or null, found a string"),
    ({"cost": True}, "cost: expected a number or null, found a boolean"),
    ({"program": 3}, "program: expected a string or null, found a number"),
    ({"parameters": [SECRET]}, "parameters: expected an object or null, found a list"),
    ({"time": 1.0}, "time: expected a list or null, found a number"),
    (
        {"time": [[0.0], [1.0]]},
        "time: expected a list of equally shaped entries of finite numbers, found lists nested too deeply",
    ),
    ({"configurations": [[[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.0]]]}, "configurations: .* found rows of different shapes"),
    ({"configurations": [[[1.0, SECRET]]]}, "configurations: .* found a string among the numbers"),
    ({"configurations": [[[1.0, None]]]}, "configurations: .* found null among the numbers"),
    ({"velocities": {"a": 1}}, "velocities: expected a list or null, found an object"),
    ({"shape": [[True]]}, "shape: .* found a boolean among the numbers"),
]


@pytest.mark.parametrize(
    "change, message", BAD_FIELDS, ids=[next(iter(c)) + "=" + repr(list(c.values())[0])[:12] for c, _ in BAD_FIELDS]
)
def test_mistyped_fields_and_unknown_versions_are_refused_by_name(tmp_path, change, message):
    path = tmp_path / "r.json"
    data = json.loads(json.dumps(results.to_jsonable(record()))) | {"format_version": 1} | change
    path.write_text(json.dumps(data).replace("Infinity", "1e999"))
    with pytest.raises(results.FileError, match=f"^{path}: {message}") as caught:
        results.read_result(path)
    one_line_error(caught.value)


def test_broken_files_are_refused_in_one_line(tmp_path, monkeypatch):
    good = tmp_path / "good.json"
    results.write_result(good, record(status=SECRET))
    text = good.read_text()
    cases = {
        "truncated": (text[: len(text) // 2], "not valid JSON .* at line"),
        "empty": ("", "not valid JSON"),
        "NaN": (text.replace('"cost": 1.5', '"cost": NaN'), "NaN or Infinity"),
        "deep": ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
        "a list": ("[1, 2]", "expected a JSON object, found a list"),
        "not UTF-8": (b"\xff\xfe" + text.encode(), "not UTF-8 text"),
        "huge integer": ('{"N": ' + "9" * 5000 + "}", "an integer of more than 30 digits"),
        "huge float": ('{"cost": 1' + "0" * 400 + ".0}", "holds NaN or Infinity"),
        "integer beyond a float": ('{"cost": 1' + "0" * 400 + "}", "an integer of more than 30 digits"),
        "duplicate key": ('{"success": false, "success": true}', "has an object with 'success' twice"),
        "foreign": (json.dumps({"a": SECRET}), "not a dgmc result file, it lacks the keys"),
    }
    for name, (content, message) in cases.items():
        path = tmp_path / f"{name}.json"
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
        with pytest.raises(results.FileError, match=message) as caught:
            results.read_result(path)
        assert str(path) in one_line_error(caught.value), name
    big = tmp_path / "big.json"
    with open(big, "wb") as stream:  # sparse: no disk used
        stream.truncate(limits.MAX_FILE_BYTES + 1)
    with pytest.raises(results.FileError, match=f"more than the limit of {limits.MAX_FILE_BYTES}"):
        results.read_result(big)
    monkeypatch.setattr(limits, "MAX_FILE_BYTES", 100)
    with pytest.raises(results.FileError, match="more than the limit of 100"):
        results.read_result(good)


def test_non_regular_files_are_refused_without_hanging(tmp_path):
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)  # open() would block until a writer came
    for path, message in (
        (fifo, "not a regular file"),
        (tmp_path, "is a directory"),
        (tmp_path / "none.json", "no such result file"),
    ):
        with pytest.raises(results.FileError, match=message) as caught:
            results.read_result(path)
        one_line_error(caught.value)


# ------------------------------------------------------------------------------ the dgmc command
@pytest.fixture
def fake_run(monkeypatch):
    """so3-reorientation's run replaced by one returning the record in ``outcome`` (or failing the
    test when called with ``outcome["forbid"]``)."""
    outcome = {"record": record(), "forbid": False, "calls": 0}

    def run(options):
        assert not outcome["forbid"], "the program ran although an output path was bad"
        outcome["calls"] += 1
        if "during" in outcome:
            outcome["during"]()
        return {k: v for k, v in outcome["record"].items() if k != "program"}

    monkeypatch.setattr(so3_reorientation, "run", run)
    return outcome


def test_bad_output_paths_exit_2_before_the_run(odd_paths, tmp_path, fake_run, capsys):
    fake_run["forbid"] = True
    cases = {**odd_paths, "empty": ""}
    for reason, path in cases.items():
        for option in ("--out", "--html"):
            capsys.readouterr()
            assert main(["run", "so3-reorientation", "--N", "4", option, str(path)]) == 2, (reason, option)
            error = capsys.readouterr().err
            assert error.count("\n") == 1 and error.startswith(f"dgmc: run so3-reorientation: {option} "), error
    assert (tmp_path / "target.json").read_text() == "precious\n" and not (tmp_path / "missing").exists()
    assert (
        main(["run", "so3-reorientation", "--out", str(tmp_path / "a.json"), "--html", str(tmp_path / "a.json")]) == 2
    )
    assert "the same file as --out" in capsys.readouterr().err
    assert main(["run", "so3-reorientation", "--plots", ""]) == 2
    assert "--plots '': the directory name is empty" in capsys.readouterr().err


def test_output_options_of_the_programs_are_checked(tmp_path, monkeypatch, capsys):
    import dgmc_drake.programs.integrators as integrators

    monkeypatch.setattr(integrators, "bench", lambda options: pytest.fail("ran"))
    assert main(["bench", "integrators", "--quick", "--plot", str(tmp_path / "no" / "x.png")]) == 2
    assert "--plot " in capsys.readouterr().err
    fifo = tmp_path / "stream.jsonl"
    os.mkfifo(fifo)
    import dgmc_drake.programs.so3_monte_carlo as monte_carlo

    monkeypatch.setattr(monte_carlo, "bench", lambda options: pytest.fail("ran"))
    assert exit_code(["bench", "so3-monte-carlo", "--quick", "--stream", str(fifo)]) == 2  # the parser or the check
    error = capsys.readouterr().err
    assert "--stream" in error and "is a FIFO, not a regular file" in error and stat.S_ISFIFO(os.lstat(fifo).st_mode)


def exit_code(argv):
    """`main`'s exit code (it returns argparse's too)."""
    return main(argv)


def test_a_failed_rerun_keeps_the_good_result(tmp_path, fake_run, capsys):
    out = tmp_path / "canyon.json"
    assert main(["run", "so3-reorientation", "--out", str(out)]) == 0
    good = out.read_bytes()
    fake_run["record"] = record(success=False, status=SECRET)
    assert main(["run", "so3-reorientation", "--out", str(out)]) == 1
    captured = capsys.readouterr()
    beside = tmp_path / "canyon.failed.json"
    assert out.read_bytes() == good and results.read_result(beside)["success"] is False
    assert f"keeping the successful result in {out} and writing this one to {beside}" in captured.err
    # a failed run over a failed (or missing) result writes the file itself; --overwrite-failed forces it
    assert (
        main(["run", "so3-reorientation", "--out", str(beside)]) == 1
        and not (tmp_path / "canyon.failed.failed.json").exists()
    )
    assert main(["run", "so3-reorientation", "--out", str(out), "--overwrite-failed"]) == 1
    assert results.read_result(out)["success"] is False
    assert cli.failed_path("x").name == "x.failed.json" and cli.failed_path("a/b.c.json").name == "b.c.failed.json"


def test_a_write_that_fails_at_the_end_says_so_and_prints_the_summary(tmp_path, fake_run, capsys):
    folder = tmp_path / "sub"
    folder.mkdir()
    fake_run["during"] = lambda: shutil.rmtree(folder)  # the folder vanishes while solving
    assert main(["run", "so3-reorientation", "--out", str(folder / "r.json")]) == 2
    captured = capsys.readouterr()
    assert (
        captured.err.count("\n") == 1
        and "the result was not written" in captured.err
        and "does not exist" in captured.err
    )
    assert "so3-reorientation: success=True status=ok" in captured.out


def test_N_above_the_limit_is_refused_by_the_parser(capsys, fake_run):
    fake_run["forbid"] = True
    for text, message in (
        (str(limits.MAX_SEGMENTS + 1), f"expected at most {limits.MAX_SEGMENTS}, got {limits.MAX_SEGMENTS + 1}"),
        ("1e9", "expected an integer, got '1e9'"),
        ("9" * 100, "expected at most"),
    ):
        assert main(["run", "so3-reorientation", "--N", text]) == 2
        error = capsys.readouterr().err
        assert f"argument --N: {message}" in error and len(error.splitlines()[-1]) < 200


def test_a_tutorial_whose_stored_data_is_truncated_exits_2_in_one_line(tmp_path):
    data = tmp_path / "tutorials" / "data"
    shutil.copytree(cli.TUTORIALS_DIR / "data", data)
    shutil.copy(cli.TUTORIALS_DIR / "04_helicopter_canyon.py", data.parent)
    text = (data / "canyon.json").read_text()
    (data / "canyon.json").write_text(text[: len(text) // 3])
    script = textwrap.dedent(f"""
        import sys
        from pathlib import Path
        import dgmc_drake.cli as cli
        cli.TUTORIALS_DIR = Path({str(data.parent)!r})
        sys.exit(cli.main(["tutorial", "helicopter-canyon"]))
    """)
    env = {**os.environ, "DGMC_TUTORIAL_SHORT": "1", "DGMC_TUTORIAL_PLOTS": str(tmp_path), "MPLBACKEND": "Agg"}
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=tmp_path, env=env
    )
    assert done.returncode == 2, done.stderr[-2000:]
    assert "Traceback" not in done.stderr and done.stderr.strip().count("\n") == 0
    assert "canyon.json: the result file is not valid JSON" in done.stderr


# ------------------------------------------------------------------------------ primitive libraries
SHIPPED = {"point_mass": PointMassModel, "car": CarModel, "helicopter": HelicopterModel}


@pytest.mark.parametrize("name", SHIPPED)
def test_the_shipped_libraries_load_and_pass_their_verification(name):
    model = SHIPPED[name]()
    library = PrimitiveLibrary.load(model, LIBRARIES / f"{name}.json")
    stored = json.loads((LIBRARIES / f"{name}.json").read_text())["primitives"]
    assert len(library) == len(stored) and not library.failed
    for p, data in zip(library.primitives, stored):
        assert p.name == data["name"] and np.allclose(p.states, data["states"], rtol=1e-8, atol=1e-8)
        assert p.cost == pytest.approx(data["cost"], rel=1e-8) and p.compatibility <= 1e-5


@pytest.fixture(scope="module")
def point_mass_file():
    return json.loads((LIBRARIES / "point_mass.json").read_text())


def load_edited(tmp_path, data, edit):
    data = json.loads(json.dumps(data))
    edit(data)
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(data))
    return PrimitiveLibrary.load(PointMassModel(), path)


def _forged_controls(data):
    """Scales a maneuver's controls and writes the matching states, cost and displacement: a
    consistent motion, which however no longer ends on its end trim."""
    from dgmc_drake.planning.primitives import _displacement

    model = PointMassModel()
    trims = {t.name: t for t in model.trims()}
    p = next(p for p in data["primitives"] if p["kind"] == "maneuver")
    controls = 0.5 * np.array(p["controls"])
    states = model.simulate(trims[p["start"]].state, controls)
    d, miss = _displacement(model, trims[p["end"]], states[-1])
    p.update(
        controls=controls.tolist(),
        states=states.tolist(),
        cost=model.effort(controls),
        displacement=d.tolist(),
        compatibility=miss,
    )


LIBRARY_EDITS = {
    "negative cost": (lambda d: d["primitives"][9].update(cost=-1e9), r"primitives\[9\].cost: must be non-negative"),
    "cheaper cost": (
        lambda d: d["primitives"][9].update(cost=d["primitives"][9]["cost"] * 0.5),
        r"primitives\[9\].cost: not the effort",
    ),
    "string cost": (
        lambda d: d["primitives"][3].update(cost=SECRET),
        r"primitives\[3\].cost: expected a finite number, found a string",
    ),
    "missing states": (lambda d: d["primitives"][2].pop("states"), r"primitives\[2\].states: missing"),
    "missing name": (lambda d: d["primitives"][0].pop("name"), r"primitives\[0\].name: missing"),
    "short states": (
        lambda d: d["primitives"][1]["states"].pop(),
        r"primitives\[1\].states: expected shape \((\d+), 11\), found \((\d+), 11\)",
    ),
    "ragged controls": (
        lambda d: d["primitives"][1]["controls"][0].pop(),
        r"primitives\[1\].controls: .*rows of different shapes",
    ),
    "moved state": (
        lambda d: d["primitives"][50]["states"][-1].__setitem__(2, 99.0),
        r"primitives\[50\].states: not the re-simulation",
    ),
    "moved displacement": (
        lambda d: d["primitives"][50]["displacement"][0].__setitem__(2, 5.0),
        r"primitives\[50\].displacement",
    ),
    "changed control": (
        lambda d: d["primitives"][50]["controls"][0].__setitem__(0, 3.0),
        r"primitives\[50\].states: not the re-simulation",
    ),
    "forged motion": (_forged_controls, r"off the end trim's orbit"),
    "zero h": (lambda d: d["primitives"][4].update(h=0), r"primitives\[4\].h: must be positive"),
    "other h": (lambda d: d["primitives"][4].update(h=0.2), r"primitives\[4\].h: expected the model's time step"),
    "unknown kind": (lambda d: d["primitives"][4].update(kind="teleport"), r"primitives\[4\].kind: expected one of"),
    "unknown trim": (lambda d: d["primitives"][4].update(start=SECRET), r"primitives\[4\].start: not a trim"),
    "huge control": (lambda d: d["primitives"][60]["controls"][0].__setitem__(0, 1e300), r"exceeds the limit"),
    "dropped primitive": (lambda d: d["primitives"].pop(0), r"lacks 1 of the library's primitives"),
    "duplicated primitive": (lambda d: d["primitives"].append(d["primitives"][0]), r"a second primitive of that name"),
    "model not an object": (lambda d: d.update(model=[]), r"model.library: expected an object"),
    "settings mistyped": (lambda d: d["model"]["library"].update(coasting_steps="2"), r"model.library.coasting_steps"),
    "failed mistyped": (lambda d: d.update(failed=[1]), r"failed: expected a list"),
    "primitives not a list": (lambda d: d.update(primitives={}), r"not a primitive library"),
    "primitive not an object": (
        lambda d: d["primitives"].__setitem__(5, [SECRET]),
        r"primitives\[5\]: expected an object, found a list",
    ),
}


@pytest.mark.parametrize("edit, message", LIBRARY_EDITS.values(), ids=LIBRARY_EDITS)
def test_edited_libraries_are_refused_by_field(tmp_path, point_mass_file, edit, message):
    with pytest.raises(ValueError, match=message) as caught:
        load_edited(tmp_path, point_mass_file, edit)
    assert str(tmp_path / "edited.json") in one_line_error(caught.value)


def test_harmless_edits_load_and_the_library_holds_recomputed_values(tmp_path, point_mass_file):
    library = load_edited(
        tmp_path,
        point_mass_file,
        lambda d: d["primitives"][7].update(info={"note": "x"}, cost=d["primitives"][7]["cost"] * (1 + 1e-12)),
    )
    original = PrimitiveLibrary.load(PointMassModel(), LIBRARIES / "point_mass.json")
    assert library.primitives[7].info == {"note": "x"} and library.primitives[7].cost == original.primitives[7].cost
