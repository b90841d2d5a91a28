"""Fuzzing of scene files: mutations of the shipped scenes (wrong types, NaN/inf/huge/negative numbers,
deleted and added keys, deep nesting, aliases, path traversal in file references, truncated text, random
bytes) must each end in a loaded `Scene` or in a one-line `SceneError` that names the file and never
quotes a file's contents (a planted secret, outside and inside the scene's folder); never any other
exception. A few cases go through ``dgmc run car-tunnel --scene FILE``: exit 2, one line, no traceback."""

import copy
import math
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dgmc_drake.geometry.scene import Scene, SceneError, builtin_scenes, load_scene, scenes_folder

MARKER = "FUZZ-SECRET-c41d"
"""The content of the planted secrets; no error message may contain it."""

SHIPPED = {name: yaml.safe_load((scenes_folder() / f"{name}.yaml").read_text()) for name in builtin_scenes()}
DATA_FILES = sorted(p.name for p in scenes_folder().iterdir() if p.suffix in (".csv", ".obj", ".npy"))
FILE_REFERENCES = (
    "../secret.csv",
    "../../secret.csv",
    "{secret}",
    "inside_secret.csv",
    "inside_secret.npy",
    "inside_secret.obj",
    "link.csv",
    "missing.csv",
    "",
    ".",
    "..",
    "/dev/zero",
    "/proc/self/environ",
    "pipe.csv",
    "a\x00b.csv",
    "../" * 30 + "etc/passwd",
    "canyon_heights.csv",
    "sub/../canyon_heights.csv",
)


TAGGED = (
    "2026-13-45",
    "!!float abc",
    "!!int 0x",
    "!!bool maybe",
    "!!timestamp xyz",
    "!!binary '@@'",
    "!!set [1]",
    "!!python/object/apply:os.system ['true']",
    "!!omap 3",
    f"!!str {MARKER}",
    "!!null x",
    "!custom 1",
)


@pytest.fixture(scope="module")
def playground(tmp_path_factory):
    """A folder holding the secret (``secret.csv``) and, inside it, the scene folder ``scene/`` with the
    shipped data files, an in-folder secret in three formats, a symlink to the outside secret and a FIFO."""
    root = tmp_path_factory.mktemp("fuzz")
    (root / "secret.csv").write_text(f"{MARKER}\n1,2\n")
    folder = root / "scene"
    folder.mkdir()
    for name in DATA_FILES:
        shutil.copy(scenes_folder() / name, folder / name)
    (folder / "inside_secret.csv").write_text(f"1,2\n3,{MARKER}\n")
    (folder / "inside_secret.npy").write_text(f"\x93NUMPY{MARKER}")
    (folder / "inside_secret.obj").write_text(f"v 0 0 {MARKER}\nf 1 2 3\n")
    (folder / "link.csv").symlink_to(root / "secret.csv")
    os.mkfifo(folder / "pipe.csv")
    (folder / "sub").mkdir()
    return folder


def _paths(data, prefix=()):
    """Every (path of keys and indices) into the data, the root included."""
    out = [prefix]
    if isinstance(data, dict):
        for key, value in data.items():
            out += _paths(value, prefix + (key,))
    elif isinstance(data, list):
        for i, value in enumerate(data):
            out += _paths(value, prefix + (i,))
    return out


def _reaches(data, target, seen=None):
    """True if ``target`` (by identity) is ``data`` or inside it."""
    seen = set() if seen is None else seen
    if data is target:
        return True
    if id(data) in seen or not isinstance(data, (dict, list)):
        return False
    seen.add(id(data))
    return any(_reaches(value, target, seen) for value in (data.values() if isinstance(data, dict) else data))


def _get(data, path):
    for step in path:
        data = data[step]
    return data


def _set(data, path, value):
    if not path:
        return value
    _get(data, path[:-1])[path[-1]] = value
    return data


def _nested(depth, leaf):
    for _ in range(depth):
        leaf = [leaf]
    return leaf


numbers = st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 1e7, -1.0, 0.0, -0.0, 10**400, 2**63, 1e-320])
wrong = st.one_of(
    numbers,
    st.sampled_from([None, True, "text", MARKER, [], {}, [1], [[1, 2]], {"a": 1}, [None] * 3]),
    st.text(max_size=20),
    st.integers(),
    st.floats(),
)


@st.composite
def mutated_scene(draw):
    """(the YAML text of a shipped scene with 1–4 mutations, a short description for failures)."""
    name = draw(st.sampled_from(sorted(SHIPPED)))
    data = copy.deepcopy(SHIPPED[name])
    done = [name]
    for _ in range(draw(st.integers(1, 4))):
        paths = _paths(data)
        path = draw(st.sampled_from(paths))
        kind = draw(st.sampled_from(["replace", "replace", "delete", "add", "nest", "share", "reference", "scale"]))
        done.append(f"{kind} {path}")
        if kind == "replace":
            data = _set(data, path, draw(wrong))
        elif kind == "delete" and path:
            del _get(data, path[:-1])[path[-1]]
        elif kind == "add":
            target = _get(data, path)
            if isinstance(target, dict):
                target[draw(st.sampled_from(["extra", "type", "heights", "file", "waypoints", "radius", 7, None]))] = (
                    draw(wrong)
                )
            elif isinstance(target, list):
                target.append(draw(wrong))
        elif kind == "nest":
            data = _set(data, path, _nested(draw(st.integers(1, 120)), _get(data, path)))
        elif kind == "share":  # the same object twice: yaml.dump writes an anchor and an alias
            sources = [p for p in paths if path[: len(p)] != p]  # never an ancestor: no recursive data
            if path and sources:
                source = _get(data, draw(st.sampled_from(sources)))
                # an earlier share may make the target's container an alias inside the source
                if not _reaches(source, _get(data, path[:-1])):
                    data = _set(data, path, source)
        elif kind == "reference":
            obstacles = data.get("obstacles") if isinstance(data, dict) else None
            if isinstance(obstacles, list):
                reference = draw(st.sampled_from(FILE_REFERENCES))
                obstacles.append(
                    draw(
                        st.sampled_from(
                            [
                                {"type": "heightmap", "heights": reference, "resolution": 1.0},
                                {"type": "mesh", "file": reference},
                            ]
                        )
                    )
                )
        elif kind == "scale":
            value = _get(data, path)
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                data = _set(data, path, value * draw(st.sampled_from([-1, 0, 1e3, 1e12, -1e308])))
    try:
        text = yaml.safe_dump(data, sort_keys=False)
    except (yaml.YAMLError, RecursionError):
        text = repr(data)
    edit = draw(st.sampled_from(["none", "none", "truncate", "bytes", "bomb", "deep", "tab", "tag"]))
    done.append(edit)
    if edit == "truncate":
        text = text[: draw(st.integers(0, len(text)))]
    elif edit == "bomb":
        text = (
            "a0: &a0 [0, 0, 0, 0, 0, 0, 0, 0, 0, 0]\n"
            + "".join(f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]\n" for i in range(1, 8))
            + text
        )
    elif edit == "deep":
        depth = draw(st.integers(50, 20_000))
        text += "\nguide: " + "[" * depth + "]" * depth + "\n"
    elif edit == "tag":
        text += "\nname: " + draw(st.sampled_from(TAGGED)) + "\n"
    elif edit == "tab":
        text = "\t" + text
    raw = text.encode()
    if edit == "bytes":
        at = draw(st.integers(0, len(raw)))
        raw = raw[:at] + draw(st.binary(min_size=1, max_size=12)) + raw[at:]
    return raw, "; ".join(done)


def _check(path, secret):
    """Loads ``path``: a Scene, or a one-line SceneError naming the file without the secret."""
    try:
        scene = load_scene(path)
    except SceneError as error:
        message = str(error)
        assert "\n" not in message, message
        assert path.name in message, message
        assert MARKER not in message and str(secret) not in message, message
        return None
    assert isinstance(scene, Scene)
    return scene


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)
@given(case=mutated_scene())
def test_mutated_scenes_load_or_fail_in_one_clean_line(playground, case):
    raw, description = case
    secret = playground.parent / "secret.csv"
    raw = raw.replace(b"{secret}", str(secret).encode())
    descriptor, name = tempfile.mkstemp(suffix=".yaml", dir=playground)
    path = Path(name)
    try:
        with os.fdopen(descriptor, "wb") as stream:
            stream.write(raw)
        _check(path, secret)
    except AssertionError:
        raise AssertionError(f"{description}: {raw[:300]!r}") from None
    finally:
        path.unlink()


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    reference=st.one_of(st.sampled_from(FILE_REFERENCES), st.text(max_size=40)),
    kind=st.sampled_from(["heightmap", "mesh"]),
)
def test_file_references_stay_in_the_scene_folder(playground, reference, kind):
    secret = playground.parent / "secret.csv"
    reference = reference.replace("{secret}", str(secret))
    key = "heights" if kind == "heightmap" else "file"
    data = {
        "obstacles": [
            {"type": kind, key: reference, "resolution": 1.0} if kind == "heightmap" else {"type": kind, key: reference}
        ]
    }
    path = playground / "reference.yaml"
    path.write_text(yaml.safe_dump(data))
    scene = _check(path, secret)
    if scene is not None:  # only a file inside the folder can have been read
        loaded = scene.obstacles[0].shape.params.get("file") or Path(playground / reference)
        assert Path(loaded).resolve().is_relative_to(playground.resolve())


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from(["tunnel", "bugtrap", "buoys"]), shift=st.floats(-1e5, 1e5), grow=st.floats(1e-3, 1e3))
def test_some_mutated_scenes_build_in_scenegraph(playground, name, shift, grow):
    """A few loaded mutations (shifted and scaled obstacles) are built into SceneGraph: a SceneWorld, or a
    one-line ValueError."""
    from dgmc_drake.geometry import SceneWorld

    data = copy.deepcopy(SHIPPED[name])
    for obstacle in data["obstacles"]:
        if "position" in obstacle:
            obstacle["position"] = [v + shift for v in obstacle["position"]]
        if "radius" in obstacle:
            obstacle["radius"] *= grow
    path = playground / "built.yaml"
    path.write_text(yaml.safe_dump(data))
    scene = _check(path, playground.parent / "secret.csv")
    if scene is not None:
        try:
            SceneWorld(scene)
        except ValueError as error:
            assert "\n" not in str(error) and MARKER not in str(error)


CLI_CASES = {
    "traversal": "obstacles: [{type: heightmap, heights: ../secret.csv, resolution: 1}]\n",
    "bomb": "a0: &a0 [0, 0, 0, 0, 0, 0, 0, 0, 0, 0]\n"
    + "".join(f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]\n" for i in range(1, 9))
    + "obstacles: []\n",
    "deep": "obstacles: []\nguide: " + "[" * 100_000 + "]" * 100_000 + "\n",
    "inside secret": "obstacles: [{type: heightmap, heights: inside_secret.csv, resolution: 1}]\n",
}


@pytest.mark.parametrize("case", sorted(CLI_CASES))
def test_the_cli_refuses_bad_scenes_with_exit_2(playground, case):
    path = playground / f"cli_{case.replace(' ', '_')}.yaml"
    path.write_text(CLI_CASES[case])
    run = subprocess.run(
        [sys.executable, "-m", "dgmc_drake.cli", "run", "car-tunnel", "--scene", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=playground,
    )
    assert run.returncode == 2, (run.returncode, run.stderr[-2000:])
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and path.name in lines[0], run.stderr[-2000:]
    assert "Traceback" not in run.stderr and MARKER not in run.stderr + run.stdout
