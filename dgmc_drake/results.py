"""The result file every program writes with ``--out FILE.json`` (the contract in docs/results.md), and
the checked file access the package's readers and writers share.

One JSON object per run with the keys in `RESULT_KEYS` and ``"format_version": FORMAT_VERSION``
(`write_result` adds it; a file without it is an older one of version 1, read as such). Files are
written atomically (a temporary file in the same folder, then `os.replace`), so a reader never sees
half a file, and only over a regular file: a symbolic link, a FIFO, a device, a directory or a
read-only file at the path is refused (`check_output_path`), an existing file keeps its permissions.

Reading (`read_json`, `read_result`) is plain `json`, which never executes code, through checks: a
regular file of at most `limits.MAX_FILE_BYTES` bytes, UTF-8 JSON without NaN or Infinity, nested
less deeply than the interpreter's recursion limit; `read_result` then checks the format version and
the type of every contract key (`validate_result`). Every refusal is a `FileError` (a `ValueError`):
one line naming the file and the field and what was expected, never the data read from the file.
"""

import json
import math
import os
import re
import stat
import tempfile
from pathlib import Path

import numpy as np

from dgmc_drake import limits

_UMASK = os.umask(0o022)
os.umask(_UMASK)

RESULT_KEYS = (
    "program",
    "vehicle",
    "group",
    "map",
    "force_rule",
    "solver",
    "success",
    "status",
    "iterations",
    "solve_time_s",
    "N",
    "time",
    "configurations",
    "velocities",
    "controls",
    "cost",
    "max_constraint_violation",
    "min_clearance",
    "parameters",
    "scene",
)
"""Keys every result holds; ``shape`` (nonholonomic vehicles) and ``control_parameters`` are optional."""

FORMAT_VERSION = 1
"""The result file format `write_result` writes (key ``format_version``) and `read_result` reads."""


class FileError(ValueError):
    """A file that cannot be read or written as asked: one line naming the file and the reason."""


# ------------------------------------------------------------------------------------------ writing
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


def _named(path, field):
    """How an error names the path: ``--out 'x.json'`` for an option, else the path itself."""
    return f"{field} {str(path)!r}" if field else str(path)


def check_output_path(path, field=None):
    """The `Path` a file may be written to (atomically); a `FileError` naming ``field`` (e.g. "--out")
    and the path otherwise: the name is not empty and not a folder's, its folder exists and is
    writable, and the path is absent or a regular file (not followed when a symbolic link) that the
    user may write."""
    text = os.fspath(path) if isinstance(path, os.PathLike) else path
    if not isinstance(text, str):
        raise FileError(f"{field or 'path'}: expected a file name, got a {type(path).__name__}")
    where = _named(text, field)
    if not text.strip():
        raise FileError(f"{where}: the file name is empty")
    if "\0" in text:
        raise FileError(f"{where}: the file name holds a NUL character")
    if text.endswith(("/", os.sep)) or Path(text).name in ("", ".", ".."):
        raise FileError(f"{where}: names a folder, not a file")
    path = Path(text)
    folder = path.parent
    if not folder.is_dir():
        reason = "is not a folder" if folder.exists() else "does not exist"
        raise FileError(f"{where}: its folder {str(folder)!r} {reason}")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise FileError(f"{where}: its folder {str(folder)!r} is not writable")
    try:
        status = os.lstat(path)
    except FileNotFoundError:
        return path
    except OSError as error:
        raise FileError(f"{where}: cannot inspect it ({error.strerror or type(error).__name__})") from None
    mode = status.st_mode
    if stat.S_ISLNK(mode):
        raise FileError(f"{where}: is a symbolic link; refusing to replace it (name the file it points to)")
    if stat.S_ISDIR(mode):
        raise FileError(f"{where}: is a directory, not a file")
    if not stat.S_ISREG(mode):
        kind = (
            "a FIFO"
            if stat.S_ISFIFO(mode)
            else "a character device"
            if stat.S_ISCHR(mode)
            else "a block device"
            if stat.S_ISBLK(mode)
            else "a socket"
            if stat.S_ISSOCK(mode)
            else "a special file"
        )
        raise FileError(f"{where}: is {kind}, not a regular file")
    if not (mode & 0o222) or not os.access(path, os.W_OK):
        raise FileError(f"{where}: is read-only")
    return path


def write_bytes_atomic(path, data, *, field=None, parents=True):
    """Writes `data` (bytes) to `path` through a temporary file in the same folder and a rename.

    The path must pass `check_output_path` (``field`` names it in errors); its folder is created
    first when ``parents`` (the default, as before; the ``dgmc`` command refuses a missing folder
    instead). An existing file keeps its mode; a new one gets 0666 less the umask. A failure is a
    `FileError` and leaves the old file, and no temporary, behind."""
    text = os.fspath(path) if isinstance(path, (str, os.PathLike)) else None
    if parents and isinstance(text, str) and text.strip() and not os.path.lexists(Path(text).parent):
        try:
            Path(text).parent.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise FileError(
                f"{_named(text, field)}: cannot create its folder ({error.strerror or type(error).__name__})"
            ) from None
    path = check_output_path(path, field)
    try:
        mode = stat.S_IMODE(os.lstat(path).st_mode)
    except FileNotFoundError:
        mode = 0o666 & ~_UMASK  # mkstemp's 0600 would make results private
    try:
        handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as error:
        raise FileError(
            f"{_named(path, field)}: cannot write there ({error.strerror or type(error).__name__})"
        ) from None
    try:
        os.chmod(temporary, mode)
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException as error:
        os.unlink(temporary)
        if isinstance(error, OSError):
            raise FileError(
                f"{_named(path, field)}: could not write it ({error.strerror or type(error).__name__})"
            ) from None
        raise


def write_text_atomic(path, text, *, field=None, parents=True):
    """Writes `text` (UTF-8) to `path` atomically (`write_bytes_atomic`)."""
    write_bytes_atomic(path, text.encode("utf-8"), field=field, parents=parents)


def write_json_atomic(path, data, *, field=None, parents=True):
    """Writes `data` as JSON to `path` atomically (`write_bytes_atomic`)."""
    write_text_atomic(
        path, json.dumps(to_jsonable(data), indent=1, allow_nan=False) + "\n", field=field, parents=parents
    )


def write_result(path, record, *, field=None, parents=True):
    """Checks `record` against the contract and writes it atomically (`write_bytes_atomic`), with
    ``format_version`` first."""
    missing = [key for key in RESULT_KEYS if key not in record]
    if missing:
        raise ValueError(f"result record lacks the keys {missing}")
    record = {"format_version": FORMAT_VERSION, **{k: v for k, v in record.items() if k != "format_version"}}
    write_json_atomic(path, record, field=field, parents=parents)


# ------------------------------------------------------------------------------------------ reading
class _NonFinite(Exception):
    pass


def _refuse_constant(_name):
    raise _NonFinite


def _finite_float(text):
    """A JSON float that must stay finite: ``1e400`` would read as inf."""
    value = float(text)
    if not math.isfinite(value):
        raise _NonFinite
    return value


_INTEGER_DIGITS = 30
"""Longest integer a file read here may hold (no field needs more; longer ones overflow a float)."""


class _HugeInteger(Exception):
    pass


def _moderate_int(text):
    if len(text.lstrip("-")) > _INTEGER_DIGITS:
        raise _HugeInteger
    return int(text)


class _DuplicateKey(Exception):
    pass


def _unique_keys(pairs):
    """A JSON object as a dict, refusing a key given twice (json keeps the last one silently)."""
    result = dict(pairs)
    if len(result) != len(pairs):
        seen = set()
        for key, _ in pairs:
            if key in seen:
                raise _DuplicateKey(key)
            seen.add(key)
    return result


def open_untrusted(path, where, what="file"):
    """A read-only descriptor of ``path`` that cannot block (a FIFO opens without a writer) nor leak into
    child processes; a `FileError` beginning with ``where`` if it cannot be opened."""
    try:
        return os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise FileError(f"{where}: no such {what}") from None
    except OSError as error:
        raise FileError(f"{where}: cannot open the {what} ({error.strerror or type(error).__name__})") from None


def read_json(path, what="file", *, max_bytes=None):
    """The JSON value in the file at `path`, read through checks (module docstring): a `FileError`
    naming the file (and ``what`` it should be, e.g. "result file") when it is missing, not a regular
    file, larger than ``max_bytes`` (default `limits.MAX_FILE_BYTES`), not UTF-8, not JSON, holds NaN
    or Infinity, or is nested too deeply. No code runs, nothing from the file is echoed."""
    limit = limits.MAX_FILE_BYTES if max_bytes is None else int(max_bytes)
    name = str(path)
    handle = open_untrusted(path, name, what)
    try:
        status = os.fstat(handle)
        if not stat.S_ISREG(status.st_mode):
            kind = "a directory" if stat.S_ISDIR(status.st_mode) else "not a regular file"
            raise FileError(f"{name}: the {what} is {kind}")
        if status.st_size > limit:
            raise FileError(f"{name}: the {what} has {status.st_size} bytes, more than the limit of {limit}")
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(handle, min(1 << 20, limit + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > limit:
            raise FileError(f"{name}: the {what} has more than the limit of {limit} bytes")
    except OSError as error:
        raise FileError(f"{name}: cannot read the {what} ({error.strerror or type(error).__name__})") from None
    finally:
        os.close(handle)
    return parse_json(b"".join(chunks), f"{name}: the {what}")


def parse_json(data, where):
    """The JSON value of ``data`` (bytes or text), read without trusting it: a `FileError` that begins
    with ``where`` when it is not UTF-8, not JSON, holds NaN or Infinity, is nested too deeply or holds
    a number Python cannot convert; the message gives positions, never the data."""
    try:
        text = data.decode("utf-8") if isinstance(data, bytes) else data
        return json.loads(
            text,
            parse_constant=_refuse_constant,
            parse_float=_finite_float,
            parse_int=_moderate_int,
            object_pairs_hook=_unique_keys,
        )
    except _DuplicateKey as error:
        key = str(error)
        shown = repr(key) if re.fullmatch(r"[A-Za-z0-9_.-]{1,40}", key) else "a key"
        raise FileError(f"{where} has an object with {shown} twice") from None
    except _HugeInteger:
        raise FileError(f"{where} holds an integer of more than {_INTEGER_DIGITS} digits") from None
    except UnicodeDecodeError as error:
        raise FileError(f"{where} is not UTF-8 text (byte {error.start})") from None
    except json.JSONDecodeError as error:  # its message holds positions only
        raise FileError(
            f"{where} is not valid JSON ({error.msg} at line {error.lineno} column {error.colno})"
        ) from None
    except _NonFinite:
        raise FileError(f"{where} holds NaN or Infinity, which JSON does not allow") from None
    except RecursionError:
        raise FileError(f"{where} is nested too deeply") from None
    except ValueError:  # e.g. an integer of more digits than Python converts
        raise FileError(f"{where} holds a number that cannot be read") from None


def json_type(value):
    """A value's JSON type, for error messages (never the value itself)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "an object"
    return f"a {type(value).__name__}"


def is_number(value):
    """Whether a JSON value is a number (not a boolean)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def array_shape(value, depth):
    """The shape (a tuple) of a finite number or a rectangular nest of lists of finite numbers at most
    ``depth`` lists deep; else a string saying what was found instead (for error messages: it never
    holds the data)."""
    if is_number(value):
        return () if math.isfinite(value) else "a non-finite number"
    if not isinstance(value, list):
        return f"{json_type(value)} among the numbers"
    if depth == 0:
        return "lists nested too deeply"
    shapes = set()
    for item in value:
        shape = array_shape(item, depth - 1)
        if isinstance(shape, str):
            return shape
        shapes.add(shape)
        if len(shapes) > 1:
            return "rows of different shapes"
    return (len(value),) + (shapes.pop() if shapes else ())


def _string(value):
    return None if isinstance(value, str) else f"expected a string or null, found {json_type(value)}"


def _boolean(value):
    return None if isinstance(value, bool) else f"expected true or false, found {json_type(value)}"


def _count(value):
    if isinstance(value, int) and not isinstance(value, bool):
        return None if value >= 0 else "expected a non-negative integer, found a negative one"
    return f"expected a non-negative integer or null, found {json_type(value)}"


def _finite(value):
    if is_number(value):
        return None if math.isfinite(value) else "expected a finite number, found a non-finite one"
    return f"expected a number or null, found {json_type(value)}"


def _duration(value):
    problem = _finite(value)
    return problem or (None if value >= 0 else "expected a non-negative number, found a negative one")


def _mapping(value):
    return None if isinstance(value, dict) else f"expected an object or null, found {json_type(value)}"


def _array(rank):
    """A list of equally shaped entries of finite numbers, each of ``rank`` dimensions at most."""

    def check(value):
        if not isinstance(value, list):
            return f"expected a list or null, found {json_type(value)}"
        shape = array_shape(value, rank + 1)
        if isinstance(shape, str):
            return f"expected a list of equally shaped entries of finite numbers, found {shape}"
        return None

    return check


RESULT_FIELDS = {
    "program": _string,
    "vehicle": _string,
    "group": _string,
    "map": _string,
    "force_rule": _string,
    "solver": _string,
    "success": _boolean,
    "status": _string,
    "iterations": _count,
    "solve_time_s": _duration,
    "N": _count,
    "time": _array(0),
    "configurations": _array(2),
    "velocities": _array(2),
    "controls": _array(2),
    "cost": _finite,
    "max_constraint_violation": _finite,
    "min_clearance": _finite,
    "parameters": _mapping,
    "scene": _string,
    "shape": _array(2),
    "control_parameters": _array(2),
}
"""The check of each contract key (and of the optional ``shape`` and ``control_parameters``): a
function of the value returning None when it is acceptable, else what was expected and what was
found. Every key but ``success`` may be null (not applicable, or a non-finite number); ``time`` is a
list of numbers, the trajectories lists of equally shaped numbers, vectors or matrices."""


def validate_result(record, name="result"):
    """`record` itself when it is a result of a known format version whose contract keys have the
    right types (`RESULT_FIELDS`); a `FileError` naming ``name`` and the field otherwise."""
    if not isinstance(record, dict):
        raise FileError(f"{name}: not a dgmc result file, expected a JSON object, found {json_type(record)}")
    version = record.get("format_version", 1)
    if not (isinstance(version, int) and not isinstance(version, bool) and version == FORMAT_VERSION):
        raise FileError(f"{name}: format_version: unsupported (this reader knows version {FORMAT_VERSION} only)")
    missing = [key for key in RESULT_KEYS if key not in record]
    if missing:
        raise FileError(f"{name}: not a dgmc result file, it lacks the keys {missing}")
    for key, check in RESULT_FIELDS.items():
        if key in record:
            value = record[key]
            problem = None if value is None and key != "success" else check(value)
            if problem:
                raise FileError(f"{name}: {key}: {problem}")
    return record


def read_result(path):
    """Reads and checks a result file (`read_json`, then `validate_result`); a file without
    ``format_version`` is read as version 1."""
    return validate_result(read_json(path, "result file"), str(path))
