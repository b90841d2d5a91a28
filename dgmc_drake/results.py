"""The result file every program writes with ``--out FILE.json`` (the contract in DESIGN.md).

One JSON object per run with the keys in `RESULT_KEYS`. Files are written atomically (a temporary
file in the same folder, then `os.replace`), so a reader never sees half a file; loading is plain
`json.load`, which never executes code.
"""

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

_UMASK = os.umask(0o022)
os.umask(_UMASK)

RESULT_KEYS = (
    "program", "vehicle", "group", "map", "force_rule", "solver", "success", "status", "iterations",
    "solve_time_s", "N", "time", "configurations", "velocities", "controls", "cost",
    "max_constraint_violation", "min_clearance", "parameters", "scene",
)
"""Keys every result holds; ``shape`` (nonholonomic vehicles) and ``control_parameters`` are optional."""


def to_jsonable(value):
    """numpy arrays and scalars as lists and Python numbers; non-finite floats as null."""
    if isinstance(value, dict):
        return {str(key): to_jsonable(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(item) for item in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if value is None or isinstance(value, str):
        return value
    raise TypeError(f"cannot write a value of type {type(value).__name__} to JSON: {value!r}")


def write_bytes_atomic(path, data):
    """Writes `data` (bytes) to `path` through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.chmod(temporary, 0o666 & ~_UMASK)  # mkstemp's 0600 would make results private
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException:
        os.unlink(temporary)
        raise


def write_text_atomic(path, text):
    """Writes `text` (UTF-8) to `path` atomically."""
    write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path, data):
    """Writes `data` as JSON to `path` atomically."""
    write_text_atomic(path, json.dumps(to_jsonable(data), indent=1, allow_nan=False) + "\n")


def write_result(path, record):
    """Checks `record` against the contract and writes it atomically."""
    missing = [key for key in RESULT_KEYS if key not in record]
    if missing:
        raise ValueError(f"result record lacks the keys {missing}")
    write_json_atomic(path, record)


def read_result(path):
    """Reads a result file (plain JSON)."""
    with open(path) as stream:
        record = json.load(stream)
    missing = [key for key in RESULT_KEYS if key not in record]
    if missing:
        raise ValueError(f"{path}: not a dgmc result file, it lacks the keys {missing}")
    return record
