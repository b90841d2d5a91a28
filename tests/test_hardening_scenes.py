"""Hardening of scene files and of Meshcat: a scene's file references stay in its folder, errors never
quote a file's contents, YAML bombs and deep nesting are refused fast, the documented limits hold, and
every Meshcat the project starts listens on loopback only unless ``DGMC_MESHCAT_HOST`` says otherwise."""

import math
import os
import textwrap
import time

import numpy as np
import psutil
import pytest

from dgmc_drake import limits
from dgmc_drake.geometry import scene as scene_module
from dgmc_drake.geometry.scene import SceneError, load_scene

MARKER = "SECRET-MARKER-7f3a"


def _write(folder, text, name="scene.yaml"):
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


def _refused(path, *fragments, **options):
    """The one-line SceneError of loading ``path``; it names the file and each fragment, and quotes no
    secret."""
    with pytest.raises(SceneError) as error:
        load_scene(path, **options)
    message = str(error.value)
    assert "\n" not in message and path.name in message and MARKER not in message, message
    for fragment in fragments:
        assert fragment in message, message
    return message


@pytest.fixture
def secret(tmp_path):
    """A file outside the scene folder ``tmp_path / "scene"`` whose first line is the marker."""
    (tmp_path / "scene").mkdir()
    path = tmp_path / "secret.csv"
    path.write_text(f"{MARKER}\nroot:x:0:0\n")
    return path


HEIGHTMAP = "obstacles: [{type: heightmap, heights: %s, resolution: 1}]\n"


# ---------------------------------------------------------------- file references


def test_an_absolute_reference_outside_the_scene_folder_is_refused(secret):
    path = _write(secret.parent / "scene", HEIGHTMAP % secret)
    _refused(path, "obstacles[0].heights", "outside the scene's folder")


def test_a_relative_reference_that_climbs_out_is_refused(secret):
    path = _write(secret.parent / "scene", HEIGHTMAP % "../secret.csv")
    _refused(path, "obstacles[0].heights", "outside the scene's folder")
    path = _write(secret.parent / "scene", "obstacles: [{type: mesh, file: ../../../../etc/passwd.obj}]\n")
    _refused(path, "obstacles[0].file", "outside the scene's folder")


def test_a_symlink_out_of_the_scene_folder_is_refused(secret):
    folder = secret.parent / "scene"
    (folder / "link.csv").symlink_to(secret)
    _refused(_write(folder, HEIGHTMAP % "link.csv"), "outside the scene's folder")


def test_allowed_folders_admit_a_shared_file(tmp_path):
    shared, folder = tmp_path / "shared", tmp_path / "scene"
    shared.mkdir(), folder.mkdir()
    np.savetxt(shared / "grid.csv", np.zeros((3, 3)), delimiter=",")
    path = _write(folder, HEIGHTMAP % "../shared/grid.csv")
    _refused(path, "outside the scene's folder")
    scene = load_scene(path, allowed_folders=[shared])
    assert scene.obstacles[0].shape.params["heights"].shape == (3, 3)


def test_a_fifo_or_folder_reference_is_not_a_regular_file(tmp_path):
    os.mkfifo(tmp_path / "pipe.csv")
    (tmp_path / "dir.csv").mkdir()
    began = time.perf_counter()
    _refused(_write(tmp_path, HEIGHTMAP % "pipe.csv"), "not a regular file")
    _refused(_write(tmp_path, HEIGHTMAP % "dir.csv"), "not a regular file")
    assert time.perf_counter() - began < 5


def test_a_reference_larger_than_the_limit_is_refused_unread(tmp_path, monkeypatch):
    np.savetxt(tmp_path / "grid.csv", np.zeros((30, 30)), delimiter=",")
    monkeypatch.setattr(limits, "MAX_FILE_BYTES", 100)
    _refused(_write(tmp_path, HEIGHTMAP % "grid.csv"), "obstacles[0].heights", "larger than the limit")


def test_a_height_file_that_is_not_a_grid_is_not_quoted(tmp_path):
    (tmp_path / "bad.csv").write_text(f"1,2\n{MARKER},3\n")
    _refused(
        _write(tmp_path, HEIGHTMAP % "bad.csv"), "cannot read 'bad.csv' as a comma-separated grid of finite numbers"
    )
    (tmp_path / "bad.npy").write_text(f"{MARKER}\n")
    _refused(_write(tmp_path, HEIGHTMAP % "bad.npy"), "cannot read 'bad.npy' as a NumPy array")
    np.save(tmp_path / "objects.npy", np.array([[MARKER, 1], [2, 3]], dtype=object), allow_pickle=True)
    _refused(_write(tmp_path, HEIGHTMAP % "objects.npy"), "cannot read 'objects.npy'")


def test_a_mesh_file_that_is_not_a_mesh_is_not_quoted(tmp_path):
    (tmp_path / "rock.stl").write_text(f"solid {MARKER}\nfacet normal nonsense\n")
    _refused(_write(tmp_path, "obstacles: [{type: mesh, file: rock.stl}]\n"), "obstacles[0].file")
    (tmp_path / "rock.dae").write_text("<xml/>")
    _refused(_write(tmp_path, "obstacles: [{type: mesh, file: rock.dae}]\n"), "must end in one of")


def test_the_scene_file_itself_must_be_a_small_regular_file(tmp_path, monkeypatch):
    os.mkfifo(tmp_path / "pipe.yaml")
    _refused(tmp_path / "pipe.yaml", "not a regular file")
    path = _write(tmp_path, "obstacles: []\n" + "# padding\n" * 20)
    monkeypatch.setattr(limits, "MAX_FILE_BYTES", 100)
    _refused(path, "larger than the limit")


def test_a_builtin_name_cannot_climb_out_of_the_scenes_folder():
    with pytest.raises(SceneError, match="unknown scene"):
        load_scene("../tests/canyon")


# ---------------------------------------------------------------- no file contents in messages


@pytest.mark.parametrize("value", ["2026-13-45", "!!float abc", "!!int 0x", "!!bool maybe", "!!timestamp xyz"])
def test_values_that_do_not_fit_their_yaml_type_are_scene_errors(tmp_path, value):
    _refused(_write(tmp_path, f"obstacles: []\nname: {value}\n"), "not valid YAML")


def test_yaml_syntax_errors_give_the_line_not_the_text(tmp_path):
    message = _refused(_write(tmp_path, f"obstacles: []\nname: {MARKER}: x\n"), "not valid YAML", "line 2")
    assert "mapping values are not allowed" in message
    _refused(_write(tmp_path, f"obstacles: [*{MARKER}]\n"), "not valid YAML")
    _refused(_write(tmp_path, f"obstacles: !!python/name:{MARKER} []\n"), "not valid YAML")
    _refused(_write(tmp_path, "obstacles: []\n\tname: x\n"), "not valid YAML")
    path = tmp_path / "binary.yaml"
    path.write_bytes(b"obstacles: []\nname: \xff\xfe" + MARKER.encode())
    _refused(path, "not UTF-8")
    path.write_bytes(b"obstacles: []\nname: a\x00" + MARKER.encode())
    _refused(path, "not valid YAML")


@pytest.mark.parametrize(
    "text, key",
    [
        (f"obstacles: []\nplanar: {MARKER}", "planar"),
        (f"obstacles: []\nname: [{MARKER}]", "name"),
        (f"obstacles: [{{type: {MARKER}}}]", "obstacles[0].type"),
        (f"obstacles: [{{type: sphere, radius: {MARKER}}}]", "obstacles[0].radius"),
        (f"obstacles: [{{type: box, size: {MARKER}}}]", "obstacles[0].size"),
        (f"obstacles: [{{type: box, size: [1, 1, 1], collide: {MARKER}}}]", "obstacles[0].collide"),
        (f"obstacles: [{{type: box, size: [1, 1, 1], color: [{MARKER}]}}]", "obstacles[0].color[0]"),
        (f"obstacles: [{{type: mesh, file: rock.obj, convex: {MARKER}}}]", "obstacles[0].file"),
        (
            f"obstacles: [{{name: '{MARKER} x', type: sphere, radius: 1}}, "
            f"{{name: '{MARKER} x', type: sphere, radius: 1}}]",
            "obstacles[1].name",
        ),
        (
            f"obstacles: [{{type: sphere, radius: 1, waypoints: {{time: [1, 0, '{MARKER}'], position: []}}}}]",
            "waypoints.time",
        ),
        (f"obstacles: []\n'{MARKER} key': 1", "unknown key"),
    ],
)
def test_values_read_from_the_scene_are_not_echoed(tmp_path, text, key):
    _refused(_write(tmp_path, text), key)


# ---------------------------------------------------------------- YAML limits


def test_an_alias_bomb_is_refused_fast():
    rows = "[" + ", ".join(["0"] * 10) + "]"
    lines = [f"a0: &a0 {rows}"] + [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 9)]
    text = "\n".join(lines) + "\nobstacles: []\n"
    began = time.perf_counter()
    with pytest.raises(SceneError, match="limits.MAX_YAML_NODES"):
        load_scene(_write_tmp(text))
    assert time.perf_counter() - began < 5


def _write_tmp(text, name="bomb.yaml"):
    import tempfile
    from pathlib import Path

    folder = Path(tempfile.mkdtemp())
    return _write(folder, text, name)


def test_too_many_aliases_are_refused():
    text = "r: &r [0, 0]\nobstacles: []\nguide: [" + ", ".join(["*r"] * (limits.MAX_YAML_ALIASES + 1)) + "]\n"
    with pytest.raises(SceneError, match="limits.MAX_YAML_ALIASES"):
        load_scene(_write_tmp(text))


def test_a_large_heightmap_built_from_aliases_is_refused_before_it_is_built(tmp_path):
    """The issue's bomb, within the alias limit: 250 aliases of one 300-height row."""
    row = "[" + ", ".join(["1"] * max(300, limits.MAX_HEIGHTMAP_CELLS // 200)) + "]"
    text = f"obstacles: [{{type: heightmap, resolution: 1, heights: [&row {row}, " + ", ".join(["*row"] * 249) + "]}]\n"
    began = time.perf_counter()
    _refused(_write(tmp_path, text), "obstacles[0].heights", "limits.MAX_HEIGHTMAP_CELLS")
    assert time.perf_counter() - began < 5


@pytest.mark.parametrize("opening, closing", [("[", "]"), ("{a: ", "}")])
def test_deep_nesting_is_refused_without_recursion_error(tmp_path, opening, closing):
    text = "obstacles: []\nguide: " + opening * 100_000 + closing * 100_000 + "\n"
    assert "nest" in _refused(_write(tmp_path, text))  # ours, or libyaml's own limit (1000) met first
    text = (
        "obstacles: []\nguide: "
        + opening * (limits.MAX_YAML_DEPTH + 1)
        + "0"
        + closing * (limits.MAX_YAML_DEPTH + 1)
        + "\n"
    )
    _refused(_write(tmp_path, text), "limits.MAX_YAML_DEPTH")


def test_block_nesting_at_the_limit_is_refused(tmp_path):
    text = "obstacles: []\nguide:\n" + "".join("  " * i + "-\n" for i in range(limits.MAX_YAML_DEPTH + 5))
    _refused(_write(tmp_path, text), "limits.MAX_YAML_DEPTH")


def test_a_recursive_alias_is_refused(tmp_path):
    _refused(_write(tmp_path, "obstacles: []\nguide: &g [*g]\n"), "recursive")


def test_recursion_and_memory_errors_do_not_escape(tmp_path, monkeypatch):
    path = _write(tmp_path, "obstacles: []\n")
    for error in (RecursionError, MemoryError):

        def fail(_path, error=error):
            raise error()

        monkeypatch.setattr(scene_module, "_read_yaml", fail)
        _refused(path)


# ---------------------------------------------------------------- sizes and magnitudes


def test_more_obstacles_than_the_limit_are_refused(tmp_path):
    entries = ", ".join("{type: sphere, radius: 1}" for _ in range(limits.MAX_OBSTACLES + 1))
    _refused(_write(tmp_path, f"obstacles: [{entries}]\n"), "obstacles", "limits.MAX_OBSTACLES")


SIDE = math.isqrt(limits.MAX_HEIGHTMAP_CELLS)


@pytest.mark.parametrize("shape", [(SIDE + 1, SIDE), (limits.MAX_HEIGHTMAP_CELLS // 2 + 1, 2)])
def test_height_files_larger_than_the_limit_are_refused(tmp_path, shape):
    np.savetxt(tmp_path / "big.csv", np.zeros(shape), delimiter=",", fmt="%g")
    np.save(tmp_path / "big.npy", np.zeros(shape))
    for name in ("big.csv", "big.npy"):
        _refused(_write(tmp_path, HEIGHTMAP % name), "obstacles[0].heights", "limits.MAX_HEIGHTMAP_CELLS")


def test_a_heightmap_at_the_limit_loads(tmp_path):
    np.save(tmp_path / "grid.npy", np.zeros((SIDE, SIDE)))
    assert load_scene(_write(tmp_path, HEIGHTMAP % "grid.npy")).obstacles[0].shape.params["heights"].shape == (
        SIDE,
        SIDE,
    )


@pytest.mark.parametrize(
    "text, key",
    [
        ("planar: true\nobstacles: []\nstart: {position: [0, 0], heading: 1.0e+300}", "start.heading"),
        ("obstacles: []\nstart: {position: [2.0e+6, 0, 0]}", "start.position[0]"),
        ("obstacles: []\ngoal: {position: [0, 0, 0], rpy: [0, 0, -1.0e+7]}", "goal.rpy[2]"),
        ("obstacles: []\ngoal: {position: [0, 0, 0], velocity: [0, 0, 0, 1.0e+9, 0, 0]}", "goal.velocity[3]"),
        ("obstacles: [{type: box, size: [1, 1, 1.0e+7]}]", "obstacles[0].size[2]"),
        ("obstacles: [{type: heightmap, heights: [[0, 0], [0, 0]], resolution: 1.0e+8}]", "obstacles[0].resolution"),
        ("obstacles: [{type: heightmap, heights: [[0, 0], [0, 1.0e+8]], resolution: 1}]", "obstacles[0].heights[1][1]"),
        ("obstacles: []\nplane_height: 100000000000000000000000000000", "plane_height"),
    ],
)
def test_magnitudes_beyond_the_limit_are_refused(tmp_path, text, key):
    _refused(_write(tmp_path, text), key, "limits.MAX_MAGNITUDE")


def test_mesh_vertices_beyond_the_limit_are_refused(tmp_path):
    (tmp_path / "far.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1e9\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    _refused(
        _write(tmp_path, "obstacles: [{type: mesh, file: far.obj}]\n"), "obstacles[0].file", "limits.MAX_MAGNITUDE"
    )


def test_a_mesh_in_the_scene_folder_still_loads(tmp_path):
    (tmp_path / "tet.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    scene = load_scene(_write(tmp_path, "obstacles: [{type: mesh, file: tet.obj, scale: 2}]\n"))
    assert scene.obstacles[0].shape.params["vertices"].max() == 2.0


def test_a_mesh_with_more_triangles_than_the_limit_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(limits, "MAX_MESH_FACES", 3)
    (tmp_path / "tet.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    _refused(
        _write(tmp_path, "obstacles: [{type: mesh, file: tet.obj}]\n"), "obstacles[0].file", "limits.MAX_MESH_FACES"
    )


def test_a_scene_of_more_convex_pieces_than_the_limit_is_refused_before_registering(monkeypatch):
    from pydrake.geometry import SceneGraph

    from dgmc_drake.geometry.world import SceneWorld

    monkeypatch.setattr(limits, "MAX_SCENE_PIECES", 100)  # the canyon's terrain is 1,440 pieces
    registered = []
    original = SceneGraph.RegisterAnchoredGeometry
    monkeypatch.setattr(
        SceneGraph, "RegisterAnchoredGeometry", lambda self, *a: registered.append(1) or original(self, *a)
    )
    with pytest.raises(
        SceneError,
        match=r"canyon.yaml: its obstacles make \d+ convex pieces, more than 100 "
        r"\(limits.MAX_SCENE_PIECES\)",
    ):
        SceneWorld(load_scene("canyon"))
    assert registered == []


# ---------------------------------------------------------------- Meshcat


def _listening(port):
    """The addresses this process listens on at ``port``."""
    process = psutil.Process()
    connections = (
        process.net_connections(kind="inet")
        if hasattr(process, "net_connections")
        else process.connections(kind="inet")
    )
    return {c.laddr.ip for c in connections if c.status == psutil.CONN_LISTEN and c.laddr.port == port}


def test_meshcat_listens_on_loopback_only(monkeypatch):
    from dgmc_drake.viz.meshcat_draw import start_meshcat

    monkeypatch.delenv("DGMC_MESHCAT_HOST", raising=False)
    meshcat = start_meshcat()
    addresses = _listening(meshcat.port())
    assert addresses and addresses <= {"127.0.0.1", "::1"}, addresses
    assert meshcat.web_url() == f"http://localhost:{meshcat.port()}"


def test_the_meshcat_host_variable_is_honoured(monkeypatch):
    from dgmc_drake.viz.meshcat_draw import meshcat_host, start_meshcat

    monkeypatch.setenv("DGMC_MESHCAT_HOST", "127.0.0.1")
    meshcat = start_meshcat()
    assert _listening(meshcat.port()) == {"127.0.0.1"}
    assert meshcat.web_url() == f"http://127.0.0.1:{meshcat.port()}"
    import socket

    resolve = socket.getaddrinfo  # a host name of this machine, without asking a name server
    monkeypatch.setattr(
        socket,
        "getaddrinfo",
        lambda host, *a, **k: resolve("127.0.0.1" if host == "my-host.example.org" else host, *a, **k),
    )
    for value in ("0.0.0.0", "*", "::", "::1", "my-host.example.org", "localhost"):
        monkeypatch.setenv("DGMC_MESHCAT_HOST", value)
        assert meshcat_host() == value
    monkeypatch.setenv("DGMC_MESHCAT_HOST", "")
    assert meshcat_host() == "localhost"


@pytest.mark.parametrize("value", ["a b", "http://0.0.0.0", "-bad", "host:7000", "x" * 300, "a..b"])
def test_a_bad_meshcat_host_is_refused_in_one_line(monkeypatch, value):
    from dgmc_drake.viz.meshcat_draw import start_meshcat

    monkeypatch.setenv("DGMC_MESHCAT_HOST", value)
    with pytest.raises(ValueError, match="DGMC_MESHCAT_HOST") as error:
        start_meshcat()
    assert "\n" not in str(error.value)


@pytest.mark.parametrize("loader", ["SafeLoader", "CSafeLoader"])
def test_the_yaml_limits_hold_with_either_parser(loader):
    """The limits are checked on the event stream, the same with PyYAML's Python parser and libyaml's."""
    import yaml

    if not hasattr(yaml, loader):
        pytest.skip(f"PyYAML without {loader}")
    bomb = "a0: &a0 [0, 0, 0, 0, 0, 0, 0, 0, 0, 0]\n" + "".join(
        f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]\n" for i in range(1, 9)
    )
    cases = {
        bomb: "MAX_YAML_NODES",
        "g: &g [*g]": "recursive",
        "a: " + "[" * 70 + "]" * 70: "MAX_YAML_DEPTH",
        "a: &a 1\nb: [" + ", ".join(["*a"] * (limits.MAX_YAML_ALIASES + 1)) + "]": "MAX_YAML_ALIASES",
    }
    for text, fragment in cases.items():
        with pytest.raises(scene_module._YamlLimit, match=fragment):
            scene_module._check_limits(yaml.parse(text, Loader=getattr(yaml, loader)))
    scene_module._check_limits(yaml.parse("a: &a [1, 2]\nb: [*a, *a]\nc: {d: [[1]]}", Loader=getattr(yaml, loader)))


def test_a_bad_meshcat_host_is_refused_before_the_run(monkeypatch, capsys):
    from dgmc_drake import cli
    from dgmc_drake.programs import so3_reorientation

    monkeypatch.setenv("DGMC_MESHCAT_HOST", "a b")
    monkeypatch.setattr(so3_reorientation, "run", lambda options: pytest.fail("ran"))
    assert cli.main(["run", "so3-reorientation", "--meshcat"]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "DGMC_MESHCAT_HOST" in error


# ---------------------------------------------------------------- names and file names from the scene

UNSAFE_FILE = '"SECRET\\nTOKEN\\e[31m.csv"'  # YAML escapes: a newline and an ANSI escape


@pytest.mark.parametrize(
    "reference, shown",
    [
        (UNSAFE_FILE, "a file name of 21 characters"),
        ('"' + "x" * 200 + '.csv"', "a file name of 204 characters"),
        ("missing.csv", "'missing.csv': file not found"),
        ('"sub dir/../missing.npy"', "'sub dir/../missing.npy': file not found"),
    ],
)
def test_a_referenced_file_name_is_shown_only_in_a_safe_form(tmp_path, reference, shown):
    message = _refused(_write(tmp_path, HEIGHTMAP % reference), "obstacles[0].heights", shown)
    assert "SECRET" not in message and "\x1b" not in message and "xxxxxxxxxx" not in message, message
    assert message.isprintable(), message


def test_a_file_name_outside_the_folder_or_with_a_bad_suffix_is_not_echoed(tmp_path):
    message = _refused(
        _write(tmp_path, HEIGHTMAP % '"/tmp/SECRET\\e[2J.csv"'),
        "outside the scene's folder",
        "a file name of 19 characters",
    )
    assert "SECRET" not in message and "\x1b" not in message, message
    message = _refused(
        _write(tmp_path, 'obstacles: [{type: mesh, file: "SECRET\\tTOKEN.dae"}]\n'), "must end in one of"
    )
    assert "SECRET" not in message and "\t" not in message, message


def test_a_symlinked_file_name_is_shown_safely_after_resolving(tmp_path):
    (tmp_path / "SECRET\nTOKEN.csv").write_text(f"{MARKER},1\n2,3\n")
    (tmp_path / "grid.csv").symlink_to(tmp_path / "SECRET\nTOKEN.csv")
    message = _refused(_write(tmp_path, HEIGHTMAP % "grid.csv"), "cannot read a file name of 16 characters")
    assert "SECRET" not in message, message


NASTY_NAME = "SECRET-API-KEY=abc123\\nsecond line\\e[2J" + "x" * 100_000


@pytest.mark.parametrize(
    "text, key",
    [
        (f'name: "{NASTY_NAME}"\nobstacles: []\n', "name"),
        ('name: "a\\tb"\nobstacles: []\n', "name"),
        ('name: "a\\u202eb"\nobstacles: []\n', "name"),
        ('name: ""\nobstacles: []\n', "name"),
        ("name: " + "n" * 65 + "\nobstacles: []\n", "name"),
        (f'obstacles: [{{name: "{NASTY_NAME}", type: sphere, radius: 1}}]\n', "obstacles[0].name"),
        ('obstacles: [{name: "peak\\r", type: sphere, radius: 1}]\n', "obstacles[0].name"),
        ("obstacles: [{name: " + "n" * 65 + ", type: sphere, radius: 1}]\n", "obstacles[0].name"),
    ],
)
def test_names_are_short_printable_strings(tmp_path, text, key):
    message = _refused(_write(tmp_path, text), key, "at most 64 printable characters")
    assert len(message) < 300 and "SECRET" not in message and message.isprintable(), message


def test_acceptable_names_still_load(tmp_path):
    scene = load_scene(
        _write(tmp_path, "name: Canyon – ä 2\nobstacles: [{name: " + "n" * 64 + ", type: sphere, radius: 1}]\n")
    )
    assert scene.name == "Canyon – ä 2" and scene.obstacles[0].name == "n" * 64
    assert load_scene(_write(tmp_path, "obstacles: []\n", name="x" * 80 + ".yaml")).name == "x" * 80  # the stem


def test_a_nasty_scene_name_never_reaches_a_program_message(tmp_path, capsys):
    from dgmc_drake import cli

    path = _write(tmp_path, f'name: "{NASTY_NAME}"\nplanar: false\nobstacles: []\n')
    assert cli.main(["run", "car-parking", "--scene", str(path)]) == 2
    out, error = capsys.readouterr()
    assert error.count("\n") == 1 and "SECRET" not in error + out and len(error) < 400, error[:500]


# ---------------------------------------------------------------- duplicate keys


def _loaders():
    import yaml

    python = type("_PythonLoader", (scene_module._NoDuplicateKeys, yaml.SafeLoader), {})
    return {"SafeLoader": python, "CSafeLoader": scene_module._SafeLoader if hasattr(yaml, "CSafeLoader") else None}


@pytest.mark.parametrize("loader", ["SafeLoader", "CSafeLoader"])
def test_duplicate_keys_are_refused_with_either_parser(tmp_path, monkeypatch, loader):
    chosen = _loaders()[loader]
    if chosen is None:
        pytest.skip("PyYAML without libyaml")
    monkeypatch.setattr(scene_module, "_SafeLoader", chosen)
    _refused(
        _write(tmp_path, "planar: true\nobstacles: []\nplanar: false\n"),
        "scene: duplicate key planar at line 3, column 1",
    )
    _refused(
        _write(
            tmp_path,
            "obstacles:\n  - {type: sphere, radius: 1}\n  - type: box\n    size: [1, 1, 1]\n"
            "    waypoints: {time: [0], time: [1], position: [[0, 0, 0]]}\n",
        ),
        "obstacles[1].waypoints: duplicate key time at line 5, column 28",
    )
    _refused(
        _write(tmp_path, f"obstacles: []\nbounds: {{'{MARKER}\\n': 1, '{MARKER}\\n': 2}}\n"),
        "bounds: duplicate key <a string> at line 2",
    )
    _refused(_write(tmp_path, "obstacles: []\nguide: {1: a, 0x1: b}\n"), "guide: duplicate key <1>")
    # a merge key is not a duplicate, and overriding a merged key is allowed
    text = "base: &base {type: sphere, radius: 1}\nobstacles: [{<<: *base, radius: 2}, {radius: 3, <<: *base}]\n"
    with pytest.raises(SceneError, match="unknown key"):  # base is not a scene key: the duplicates check passed
        load_scene(_write(tmp_path, text))
    import yaml

    data = yaml.load(text, Loader=chosen)
    assert [o["radius"] for o in data["obstacles"]] == [2, 3] and data["obstacles"][0]["type"] == "sphere"
    assert yaml.load("a: &a {x: 1}\nb: [*a, *a]\nc: {<<: [*a], x: 2}\n", Loader=chosen)["c"] == {"x": 2}
