"""Fuzzing the files the package reads: mutations of a real result file and of a shipped primitive
library must load as a valid object or be refused with one line (a `ValueError`) that echoes nothing
of the file; no other exception, and no mutated library that changes a primitive's physics is
accepted. Plus the `dgmc` command against unwritable output paths, run as a user would."""

import json
import os
import stat
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dgmc_drake import results
from dgmc_drake.cli import main
from dgmc_drake.planning import PointMassModel, PrimitiveLibrary
from dgmc_drake.planning.libraries import FOLDER as LIBRARIES

SECRET = "SECRET-91ab"
FUZZ = settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)

json_scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=False, allow_infinity=False),
    st.sampled_from([SECRET, "", "false", "1", 1e308, -0.0]),
)
json_values = st.recursive(
    json_scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.sampled_from([SECRET, "a", "N"]), inner, max_size=3)
    ),
    max_leaves=8,
)


def mutate_tree(data, draw, max_depth=6):
    """A copy of the JSON value ``data`` with one random change deep inside: a value replaced, a key
    deleted, an item appended or a list emptied."""
    data = json.loads(json.dumps(data))
    parent, key = None, None
    node = data
    for _ in range(draw(st.integers(0, max_depth))):
        if isinstance(node, dict) and node:
            parent, key = node, draw(st.sampled_from(sorted(node)))
        elif isinstance(node, list) and node:
            parent, key = node, draw(st.integers(0, len(node) - 1))
        else:
            break
        node = parent[key]
    action = draw(st.sampled_from(["replace", "delete", "append", "empty"]))
    if parent is None:
        return draw(json_values) if action == "replace" else data
    if action == "replace":
        parent[key] = draw(json_values)
    elif action == "delete":
        del parent[key]
    elif action == "append" and isinstance(node, list):
        node.append(draw(json_values))
    elif action == "empty" and isinstance(node, (list, dict)):
        node.clear()
    return data


def mutate_bytes(raw, draw):
    """``raw`` truncated, with a byte changed, with bytes inserted, deeply nested or wrapped."""
    action = draw(st.sampled_from(["truncate", "byte", "insert", "nest", "wrap"]))
    if action == "truncate":
        return raw[: draw(st.integers(0, len(raw) - 1))]
    if action == "byte":
        i = draw(st.integers(0, len(raw) - 1))
        return raw[:i] + bytes([draw(st.integers(0, 255))]) + raw[i + 1 :]
    if action == "insert":
        i = draw(st.integers(0, len(raw)))
        return raw[:i] + draw(st.binary(min_size=1, max_size=8)) + raw[i:]
    depth = draw(st.integers(500, 120_000))
    if action == "nest":
        return b"[" * depth + b"]" * depth
    return b'{"a":' * depth + raw + b"}" * depth


def assert_clean_refusal(error):
    text = str(error)
    assert isinstance(error, ValueError) and "\n" not in text and SECRET not in text, repr(text)


# ------------------------------------------------------------------------------ result files
@pytest.fixture(scope="module")
def real_result(tmp_path_factory):
    path = tmp_path_factory.mktemp("result") / "so3.json"
    assert main(["run", "so3-reorientation", "--N", "8", "--out", str(path)]) == 0
    return path.read_bytes()


def check_loaded_result(record):
    """What a reader may rely on once `read_result` accepted a file."""
    assert isinstance(record, dict) and set(results.RESULT_KEYS) <= set(record)
    assert isinstance(record["success"], bool)
    for key in ("N", "iterations"):
        assert record[key] is None or (type(record[key]) is int and record[key] >= 0)
    for key in ("cost", "solve_time_s", "max_constraint_violation", "min_clearance"):
        assert record[key] is None or (type(record[key]) in (int, float) and np.isfinite(record[key]))
    for key in ("time", "configurations", "velocities", "controls"):
        if record[key] is not None:
            array = np.array(record[key], dtype=float)
            assert np.all(np.isfinite(array)) and array.dtype == float


def read_mutated_result(path, raw):
    path.write_bytes(raw)
    try:
        check_loaded_result(results.read_result(path))
    except ValueError as error:
        assert_clean_refusal(error)


@FUZZ
@given(data=st.data())
def test_mutated_result_trees_load_valid_or_are_refused_in_one_line(real_result, tmp_path, data):
    tree = mutate_tree(json.loads(real_result), data.draw)
    read_mutated_result(tmp_path / "mutated.json", json.dumps(tree).encode())


@FUZZ
@given(data=st.data())
def test_mutated_result_bytes_load_valid_or_are_refused_in_one_line(real_result, tmp_path, data):
    read_mutated_result(tmp_path / "mutated.json", mutate_bytes(real_result, data.draw))


# ------------------------------------------------------------------------------ primitive libraries
@pytest.fixture(scope="module")
def shipped():
    raw = (LIBRARIES / "point_mass.json").read_bytes()
    return raw, json.loads(raw), PrimitiveLibrary.load(PointMassModel(), LIBRARIES / "point_mass.json")


def load_mutated_library(path, raw):
    path.write_bytes(raw)
    try:
        return PrimitiveLibrary.load(PointMassModel(), path)
    except ValueError as error:
        assert_clean_refusal(error)
        return None


def assert_same_physics(library, original):
    assert len(library) == len(original)
    for p, q in zip(library.primitives, original.primitives):
        assert (p.name, p.kind, p.start, p.end, p.h) == (q.name, q.kind, q.start, q.end, q.h)
        for a, b in (
            (p.states, q.states),
            (p.controls, q.controls),
            (p.displacement, q.displacement),
            (p.cost, q.cost),
        ):
            assert np.allclose(a, b, rtol=1e-8, atol=1e-8)


PHYSICS = ("cost", "states", "controls", "displacement")


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)
@given(data=st.data())
def test_a_library_whose_primitive_physics_changed_is_refused(shipped, tmp_path, data):
    _, tree, _ = shipped
    tree = json.loads(json.dumps(tree))
    index = data.draw(st.integers(0, len(tree["primitives"]) - 1), label="primitive")
    primitive = tree["primitives"][index]
    field = data.draw(st.sampled_from(PHYSICS), label="field")
    if field == "cost":
        container, key = primitive, "cost"
    else:
        row = data.draw(st.integers(0, len(primitive[field]) - 1))
        container, key = primitive[field], row
        container, key = container[row], data.draw(st.integers(0, len(container[row]) - 1))
    old = container[key]
    change = data.draw(st.floats(1e-3, 1e3) | st.floats(-1e3, -1e-3))
    container[key] = old + change * (1 + abs(old))
    with pytest.raises(ValueError) as caught:
        PrimitiveLibrary.load(PointMassModel(), _write(tmp_path, json.dumps(tree).encode()))
    assert_clean_refusal(caught.value)
    assert f"primitives[{index}]" in str(caught.value)


def _write(tmp_path, raw):
    path = tmp_path / "mutated.json"
    path.write_bytes(raw)
    return path


@FUZZ
@given(data=st.data())
def test_mutated_library_trees_load_unchanged_or_are_refused(shipped, tmp_path, data):
    _, tree, original = shipped
    if data.draw(st.booleans(), label="inside a primitive"):
        index = data.draw(st.integers(0, len(tree["primitives"]) - 1))
        tree = json.loads(json.dumps(tree))
        tree["primitives"][index] = mutate_tree(tree["primitives"][index], data.draw, max_depth=3)
    else:
        tree = mutate_tree(tree, data.draw, max_depth=3)
    library = load_mutated_library(tmp_path / "mutated.json", json.dumps(tree).encode())
    if library is not None:
        assert_same_physics(library, original)


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
)
@given(data=st.data())
def test_mutated_library_bytes_load_unchanged_or_are_refused(shipped, tmp_path, data):
    raw, _, original = shipped
    library = load_mutated_library(tmp_path / "mutated.json", mutate_bytes(raw, data.draw))
    if library is not None:
        assert_same_physics(library, original)


def test_huge_and_special_library_files_are_refused(tmp_path):
    big = tmp_path / "big.json"
    with open(big, "wb") as stream:
        stream.truncate(64 * 1024 * 1024)  # sparse
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    for path, message in ((big, "more than the limit"), (fifo, "not a regular file"), (tmp_path, "is a directory")):
        with pytest.raises(ValueError, match=message) as caught:
            PrimitiveLibrary.load(PointMassModel(), path)
        assert_clean_refusal(caught.value)


# ------------------------------------------------------------------------------ the dgmc command
def test_dgmc_refuses_unwritable_outputs_quickly_without_a_traceback(tmp_path):
    """As a user runs it, with a real (cheap) program: a FIFO and an empty name (the other refusals
    are tested in-process in test_hardening_files.py)."""
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    for target in (fifo, ""):
        started = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "dgmc_drake.cli", "run", "so3-reorientation", "--N", "4", "--out", str(target)],
            capture_output=True,
            text=True,
            timeout=120,
        )
        elapsed = time.perf_counter() - started
        assert done.returncode == 2 and done.stdout == "", (target, done.stdout, done.stderr)
        assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr and "--out" in done.stderr
        assert elapsed < 30, elapsed
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode) and sorted(os.listdir(tmp_path)) == ["fifo.json"]
