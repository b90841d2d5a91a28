"""Batch runs: one function mapped over many inputs, on all local cores or on a Dask cluster, with every
finished run streamed to disk, so an interrupted batch can be resumed.

    records = run_batch(function, inputs, *, keys=None, name=None, parameters=None,
                        executor=None, scheduler=None, workers=None,
                        out=None, resume=False, rerun_failed=False,
                        timeout=None, retries=1, progress=True, on_record=None)

``function(input)`` is called once per input, in worker processes. It must be importable by name (a
module-level function, not a lambda or a closure): the workers import its module. Its return value must be JSON-able
through `dgmc_drake.results.to_jsonable` (dicts, lists, numbers, strings, numpy arrays). Inputs are
pickled to reach the workers; they are never written to disk.

Returns one record (a plain dict, as written to the stream but without its ``digest``) per input, in
input order:

    {"key": "goal=3/direct", "index": 3, "status": "ok", "result": {...}, "error": null,
     "attempts": 1, "elapsed_s": 0.41, "worker": "host:pid"}

``status`` is one of:

- ``"ok"``: the function returned; ``result`` holds its value as JSON.
- ``"error"``: it raised. ``error`` is {"type", "message", "traceback"}; the batch goes on.
- ``"timeout"``: it ran longer than ``timeout`` seconds. ``error`` says what was done about it (below).
- ``"crash"``: the run never returned, twice (``retries + 1`` times): its worker process died
  (``os._exit``, a segfault, the out-of-memory killer), or the executor could not run it. ``error``
  holds the last exception's type and message.

``elapsed_s`` is the call's wall time, measured in the worker; ``worker`` is the host and process id
that ran it; ``attempts`` counts the runs that died with their worker, plus the one recorded.

Arguments:

- ``keys``: one string per input that identifies the run in the stream (resume skips the keys that
  are already there), or a callable input → string. The default is the input's JSON (sorted keys), so
  inputs must then be JSON-able. Keys must be unique.
- ``name``, ``parameters``: the batch's name (default: the function's qualified name) and a JSON-able
  dict of what all its runs share (e.g. N, the seed, the inertia). Both go into the stream's header,
  with the function's name; resuming a stream whose header differs is refused.
- ``executor``: any `concurrent.futures.Executor` (a `ThreadPoolExecutor`, a
  ``dask.distributed.Client(...).get_executor(pure=False)``), or a ``dask.distributed.Client``. It is
  used as is and not shut down. The default (None) is this module's own process pool (below).
- ``scheduler``: instead of ``executor``, ``"local"`` starts a Dask `LocalCluster` of ``workers``
  processes with one thread each, for this call; an address such as ``"tcp://host:8786"`` connects
  to a running Dask scheduler and uses its workers (``workers`` must then be None). Connecting may take
  at most `CONNECT_TIMEOUT_S` seconds: a scheduler that does not answer, or a server at that address
  that is not a Dask scheduler, is a `ValueError` (``scheduler='tcp://…': cannot connect to a Dask
  scheduler there (the reason)``), raised before the stream is created. To keep one
  cluster across several batches, use ``with dask_executor(scheduler, workers) as executor:``.
- ``workers``: processes of the local pool or of the `LocalCluster` (default: the cores available;
  at most `WORKERS_PER_CORE` per core).
- ``out``: the stream file (JSON Lines), or None for no file. Without ``resume`` the file must not
  exist yet. It must be a regular file (not a symbolic link, a FIFO or a device) that may be written.
- ``resume``: continue ``out``. Runs recorded there are not run again; their records are returned
  as read. A missing ``out`` starts a new batch, so ``resume=True`` can always be passed.
- ``rerun_failed``: with ``resume``, also run again the keys whose record is not ``"ok"``; the new
  record is appended and the last record of a key is the one that counts.
- ``timeout``: seconds one call may take, at most `dgmc_drake.limits.MAX_MAGNITUDE` (None: no limit).
- ``retries``: how often a run whose worker died is started again before it is recorded as a crash.
- ``progress``: a progress bar (tqdm: runs done, rate, time left) on stderr when it is a terminal.
- ``on_record(record)``: called in this process for each record, resumed ones first, then each new
  one as it finishes.

Bad arguments raise a `ValueError` that names the field and the value (``timeout=-1``, an unknown
scheduler string, duplicate keys, ``out`` that exists without ``resume``, a stream whose header does
not match, a stream that another batch is using, a scheduler that cannot be reached), before any run
starts.

The stream file. Line 1 is a header:

    {"format": "dgmc-batch/1", "name": ..., "function": "module:qualname", "parameters": {...},
     "hash": "<sha256 of name, function and parameters>"}

Then one record per line, in the order the runs finished: the fields of the returned record and
``digest``, the SHA-256 of the canonical JSON (sorted keys, compact) of its other fields with the
header's ``hash`` (`record_digest`). The digest lives on disk only: `run_batch` and `read_stream`
return records without it. It is no secret key: it catches a record edited by hand or moved between
streams, not one forged by someone who recomputes it. The file is created exclusively and locked
(``flock``, for the whole batch, released when the batch ends or its process dies), then its header
is written with one write; a second batch on the same stream, even with ``resume``, is refused at once
(``the stream is in use by another batch (pid N)``), before it reads the stream. An empty file (a
batch killed before its header was written) is resumed as a new stream. Each record is appended with
one write, then fsync'ed, so a batch that is killed loses at most the runs that were still going. A
last line without its newline (a write cut short) is ignored on resume and cut from the file before
new records are appended.

Every other line is checked before it is trusted, by `read_stream` and by ``resume``: UTF-8 JSON without NaN or
Infinity, at most `MAX_LINE_BYTES` long (a record whose line would be longer is recorded as an ``"error"`` of type
``ResultTooLarge``, without its result); the header has exactly `HEADER_FIELDS` and its hash is that of its own
name, function and parameters (an edited header is refused); a record has exactly `RECORD_FIELDS`, of their types
(``key`` a string, ``index`` an integer ≥ 0, ``status`` one of `STATUSES`, ``attempts`` an integer ≥ 1,
``elapsed_s`` a number ≥ 0 or null, ``worker`` a string or null), with ``error`` null when ``status`` is ``"ok"``,
else ``result`` null and ``error`` {"type", "message", "traceback"}, and ``digest`` that of its other fields in
this stream: a record edited after it was written (its result, status, key, anything) or moved from another stream
is refused (``the record was changed after it was written, or comes from another stream``), so ``resume`` never
uses a result the batch did not produce. A stream written by an earlier version of dgmc_drake, whose records have
no digest, is refused with that reason: start a new stream. A line that fails is a `ValueError` naming the file,
the line number and the field, never the line's content. The file as a whole has no size limit (a stream holds as
many records as the batch has runs). `read_stream` loads a stream with `json` only (no pickle, no code runs).

The local process pool (``executor=None``). A `concurrent.futures.ProcessPoolExecutor` of
``workers`` processes, started by forkserver (spawn where there is none), with up to two runs per
worker in flight. Each run tells the parent its process id and the time when it starts. So:

- a timeout stops the run: its worker process is killed (SIGKILL) at the deadline, counted from the
  run's start. The pool then breaks; the other runs in flight are started again in a new pool, not
  counted as attempts.
- a worker that dies breaks the pool, and every run in flight raises `BrokenProcessPool`. Runs that
  had not started go again, uncounted. The culprit among those that had started is found by
  starting each again alone in a new pool: one that succeeds alone is recorded normally; one that
  dies alone is retried alone up to ``retries`` times, then recorded as a crash. A worker's death
  is never recorded against a run that did not die alone.
- a new pool pays the start of its processes (about 1 s each to import Drake); that is not counted
  in any run's time or timeout.
- the pool's processes die with the batch's process, even when it is killed by SIGKILL: each worker
  watches a pipe from the batch's process and exits when it closes; on Linux the kernel also kills a
  worker whose forkserver died (``PR_SET_PDEATHSIG``, which works while the worker's Python is busy
  in C++), and the forkserver and multiprocessing's resource tracker exit when the batch's process
  and its workers are gone. Ctrl-C (SIGINT) kills the pool's workers before it propagates.

Another executor, and Dask. Runs are submitted ``4 × slots`` at a time (slots: the executor's
workers, or the Dask workers' threads, read again every 2 s, so workers that join are used). Then:

- a timeout on Dask counts from the run's start (each run logs a start event on a Dask topic of its
  batch). At the deadline the timeout is recorded, the task is cancelled and its worker is restarted
  by its nanny, which stops the call (a `LocalCluster` with processes, and ``dask worker``, have
  nannies). A worker without a nanny (``processes=False``) cannot be restarted: the call goes on until it
  returns and its result is dropped (the record says which happened). Other runs lost with a
  restarted worker go again, uncounted.
- with another executor (a thread pool, a user's process pool) a deadline counts from the
  submission, so only ``slots`` runs are in flight; at the deadline the timeout is recorded and the
  future cancelled, but a call already running is not interrupted: nothing can stop a Python thread.
- an exception raised by the executor instead of a result (Dask's `KilledWorker` when a worker
  process died, a lost connection, `BrokenProcessPool` from a user's pool) is retried up to
  ``retries`` times, then recorded as a crash. The `LocalCluster` that ``scheduler="local"`` starts
  sets ``distributed.scheduler.allowed-failures`` to 0 (Dask does not retry on its own) and
  ``distributed.scheduler.worker-saturation`` to 1.0 (a worker holds only the run it executes), so a
  run that kills its worker is started exactly twice and no other run is blamed. A scheduler of your
  own retries a run whose worker died ``allowed-failures`` times (default 3) before it reports
  `KilledWorker`, and blames every run the worker held; start it with
  ``DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES=0 DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION=1.0``
  for the same behaviour.
- Dask keeps a result on its worker until this process fetches it; a worker that dies in between
  loses it, and Dask computes it again. So on Dask a run can be executed more than once (it is
  recorded once): runs should not have side effects that must happen exactly once.
- an executor that is shut down or broken for good (submit raises) ends the batch with that
  exception; the records already streamed are kept, and ``resume`` continues from them.

For the command line, `add_arguments(parser)` adds ``--scheduler ADDRESS|local``, ``--workers N``,
``--stream FILE.jsonl``, ``--resume`` and ``--timeout S``, and `options_of(options)` turns them
into the keyword arguments of `run_batch`. The parser refuses a bad value (``--timeout nan``,
``--workers 0``, a ``--stream`` whose folder is missing) with one line naming the option, exit code 2.
"""

import argparse
import collections
import concurrent.futures as cf
import contextlib
import hashlib
import itertools
import json
import logging
import multiprocessing
import multiprocessing.forkserver
import os
import pickle
import re
import signal
import socket
import stat
import sys
import threading
import time
import traceback
import uuid
from pathlib import Path

from dgmc_drake.limits import MAX_FILE_BYTES, MAX_MAGNITUDE, WORKERS_PER_CORE
from dgmc_drake.results import check_output_path, json_type, open_untrusted, parse_json, to_jsonable

FORMAT = "dgmc-batch/1"
STATUSES = ("ok", "error", "timeout", "crash")
_SCHEDULER = re.compile(r"^(local|[a-z][a-z0-9+.-]*://\S+|[A-Za-z0-9_.-]+:\d+)$")
_POLL_S = 0.05  # how often the local pool looks for runs that started, while a timeout is set
_SLOTS_EVERY_S = 2.0
CONNECT_TIMEOUT_S = 10.0
"""Seconds that connecting to a Dask scheduler (``scheduler="tcp://host:port"``) may take before it is refused."""
_PR_SET_PDEATHSIG = 1  # prctl(2)


# --- the part that runs in the workers ---------------------------------------------------------------

_started = None  # the local pool's queue of (token, pid, start time), set in each worker


def _init_worker(started, lifeline=None):
    global _started
    _started = started
    if lifeline is not None:
        _die_with_the_batch(lifeline)


def _die_with_the_batch(lifeline):
    """Makes this pool worker exit as soon as the batch's process is gone, even killed by SIGKILL.

    ``lifeline`` is the read end of a pipe whose only write end the batch's process holds: it reads
    end-of-file when that process dies, and a thread here then ends this process. That thread needs
    the GIL, which a long call into C++ may hold, so on Linux the kernel also kills this process when
    its parent dies (``PR_SET_PDEATHSIG``). With forkserver that parent is the forkserver, which exits
    when the last copy of its "alive" pipe's write end is closed; multiprocessing gives one to every
    process it starts, so this worker closes its copy (a pool started here then starts a forkserver of
    its own). The resource tracker exits when the last of them is gone."""
    server = getattr(multiprocessing.forkserver, "_forkserver", None)
    alive = getattr(server, "_forkserver_alive_fd", None)
    if alive is not None:
        with contextlib.suppress(OSError):
            os.close(alive)
        server._forkserver_alive_fd = server._forkserver_address = None
    if sys.platform.startswith("linux"):
        parent = os.getppid()
        with contextlib.suppress(Exception):
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
        if os.getppid() != parent:  # the parent died before the request
            os._exit(1)
    threading.Thread(target=_exit_at_end_of_file, args=(lifeline,), name="dgmc-batch-lifeline", daemon=True).start()


def _exit_at_end_of_file(lifeline):
    with contextlib.suppress(EOFError, OSError):
        while True:
            lifeline.recv_bytes()
    os._exit(1)


def call(function, item):
    """Runs ``function(item)`` and returns the outcome as plain JSON types (never raises for the function's errors)."""
    began = time.perf_counter()
    try:
        result, error, status = to_jsonable(function(item)), None, "ok"
    except (Exception, SystemExit) as failure:
        result, status = None, "error"
        error = {"type": type(failure).__name__, "message": str(failure), "traceback": traceback.format_exc()}
    return {
        "status": status,
        "result": result,
        "error": error,
        "elapsed_s": time.perf_counter() - began,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
    }


def _pool_task(function, item, token):
    _started.put((token, os.getpid(), time.monotonic()))
    return call(function, item)


def _executor_task(function, item, key, attempt, topic, token):
    # key and attempt make each submission distinct, so an executor that deduplicates equal calls
    # (Dask's pure=True) still runs a retry. With a topic (Dask, with a timeout), the run says where
    # it started, so its deadline counts from then and its worker can be restarted to stop it.
    if topic is not None:
        from distributed import get_worker

        worker = get_worker()
        worker.log_event(topic, {"token": token, "worker": worker.address})
    return call(function, item)


# --- arguments -----------------------------------------------------------------------------------------


def available_cores():
    """Cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _timeout_problem(timeout):
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not 0 < timeout <= MAX_MAGNITUDE:
        return f"expected a positive number of seconds, at most {MAX_MAGNITUDE:g}"
    return None


def _check_timeout(timeout):
    if timeout is None:
        return None
    problem = _timeout_problem(timeout)
    if problem:
        raise ValueError(f"timeout={timeout!r}: {problem}, or None for no limit")
    return float(timeout)


def _count_problem(value, smallest, largest=None, why=""):
    if (
        isinstance(value, bool)
        or not isinstance(value, int)
        or value < smallest
        or (largest is not None and value > largest)
    ):
        return f"expected an integer ≥ {smallest}" + (f" and ≤ {largest}{why}" if largest is not None else "")
    return None


def _workers_problem(workers):
    cores = available_cores()
    return _count_problem(workers, 1, WORKERS_PER_CORE * cores, f" ({WORKERS_PER_CORE} per core; {cores} available)")


def _check_count(field, value, smallest):
    if value is None:
        return None
    problem = _workers_problem(value) if field == "workers" else _count_problem(value, smallest)
    if problem:
        raise ValueError(f"{field}={value!r}: {problem}")
    return value


def _scheduler_problem(scheduler):
    if not (isinstance(scheduler, str) and _SCHEDULER.match(scheduler)):
        return "expected 'local' (a LocalCluster here) or the address of a Dask scheduler, such as tcp://host:8786"
    return None


def check_scheduler(scheduler):
    """None, ``"local"`` or a scheduler address (``tcp://host:8786``, ``host:8786``); else a ValueError."""
    if scheduler is not None and _scheduler_problem(scheduler):
        raise ValueError(f"scheduler={scheduler!r}: {_scheduler_problem(scheduler)}")
    return scheduler


def _canonical(value):
    return json.dumps(to_jsonable(value), sort_keys=True, separators=(",", ":"), allow_nan=False)


def _keys(inputs, keys):
    if keys is None:
        try:
            made = [_canonical(item) for item in inputs]
        except (TypeError, ValueError) as error:
            raise ValueError(
                f"keys=None: the inputs must then be JSON-able to serve as keys ({error}); pass keys"
            ) from None
    elif callable(keys):
        made = [keys(item) for item in inputs]
    else:
        made = list(keys)
        if len(made) != len(inputs):
            raise ValueError(f"keys: {len(made)} keys for {len(inputs)} inputs")
    for key in made:
        if not isinstance(key, str):
            raise ValueError(f"keys: every key must be a string, got {key!r}")
    duplicates = [key for key, count in collections.Counter(made).items() if count > 1]
    if duplicates:
        raise ValueError(f"keys: duplicate keys {duplicates[:5]}")
    return made


def _function_name(function):
    return f"{getattr(function, '__module__', '?')}:{getattr(function, '__qualname__', repr(function))}"


def _digest(identity):
    return hashlib.sha256(_canonical(identity).encode()).hexdigest()


def make_header(name, function, parameters):
    """The stream's first line: the batch's identity (see the module docstring)."""
    try:
        parameters = to_jsonable(parameters or {})
    except TypeError as error:
        raise ValueError(f"parameters: {error}") from None
    identity = {"name": name, "function": _function_name(function), "parameters": parameters}
    return {"format": FORMAT, **identity, "hash": _digest(identity)}


# --- the stream file -----------------------------------------------------------------------------------

HEADER_FIELDS = ("format", "name", "function", "parameters", "hash")
RECORD_FIELDS = ("key", "index", "status", "result", "error", "attempts", "elapsed_s", "worker", "digest")
"""Fields of a record line. ``digest`` is on disk only: the records that `run_batch` and `read_stream`
return have the others."""
MAX_LINE_BYTES = MAX_FILE_BYTES
"""Longest line of a stream: one record is held to the size of one result file."""


def read_stream(path):
    """(header, records) of a stream file, records in file order; a cut-short last line is left out.

    Every line is checked (module docstring, "The stream file"), each record's digest too; a
    `ValueError` names the file, the line and the field, never the data read. The records returned
    have every field of `RECORD_FIELDS` but ``digest``."""
    path = Path(path)
    handle = open_untrusted(path, f"out={str(path)!r}")
    try:
        header, records, _ = _read(handle, path)
    finally:
        os.close(handle)
    return header, records


def _fields(value, fields, where, what):
    if not isinstance(value, dict):
        raise ValueError(f"{where}: not a {what} (expected a JSON object, got {json_type(value)})")
    for field in fields:
        if field not in value:
            raise ValueError(f"{where}: {field}: missing")
    if len(value) != len(fields):
        raise ValueError(f"{where}: has {len(value) - len(fields)} fields besides {', '.join(fields)}")


def _expect(valid, where, field, expected, value):
    if not valid:
        raise ValueError(f"{where}: {field}: expected {expected}, got {json_type(value)}")


def _is_int(value):
    return isinstance(value, int) and not isinstance(value, bool)


def _check_header(header, name):
    """Checks the header line (read from the file ``name``): its fields, their types, and its hash,
    recomputed from its name, function and parameters."""
    where = f"{name}: line 1"
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise ValueError(f"{name}: not a batch stream (its first line is not a {FORMAT} header)")
    _fields(header, HEADER_FIELDS, where, f"{FORMAT} header")
    for field in ("name", "function", "hash"):
        _expect(isinstance(header[field], str), where, field, "a string", header[field])
    _expect(isinstance(header["parameters"], dict), where, "parameters", "an object", header["parameters"])
    try:
        digest = _digest({field: header[field] for field in ("name", "function", "parameters")})
    except RecursionError:
        raise ValueError(f"{where}: parameters: nested too deeply") from None
    if header["hash"] != digest:
        raise ValueError(
            f"{where}: hash: not the hash of the header's name, function and parameters (the header was edited)"
        )


def record_digest(record, stream_hash):
    """The digest of a record line: the SHA-256 of the canonical JSON of the record's fields but
    ``digest``, with ``stream_hash``, the hash of its stream's header (so a record cannot be moved to
    another stream)."""
    return _digest(
        {"record": {field: record[field] for field in RECORD_FIELDS if field != "digest"}, "stream": stream_hash}
    )


def _check_record(record, where, stream_hash):
    """Checks one record line: every field present, of its type, consistent with its status, and its
    digest that of its other fields in the stream whose header hash is ``stream_hash``."""
    if isinstance(record, dict) and "digest" not in record and set(record) == set(RECORD_FIELDS) - {"digest"}:
        raise ValueError(
            f"{where}: digest: missing: the stream was written by an earlier version of dgmc_drake, "
            "without record digests; start a new stream (another file)"
        )
    _fields(record, RECORD_FIELDS, where, "batch record")
    _check_record_fields(record, where)
    _expect(isinstance(record["digest"], str), where, "digest", "a string", record["digest"])
    try:
        digest = record_digest(record, stream_hash)
    except RecursionError:
        raise ValueError(f"{where}: result: nested too deeply") from None
    if record["digest"] != digest:
        raise ValueError(
            f"{where}: digest: does not match the record: the record was changed after it was "
            "written, or comes from another stream; it is not trusted"
        )


def _check_record_fields(record, where):
    """Checks the fields of a record but its digest: of their types, consistent with its status."""
    status, error = record["status"], record["error"]
    _expect(isinstance(record["key"], str), where, "key", "a string", record["key"])
    _expect(_is_int(record["index"]) and record["index"] >= 0, where, "index", "an integer ≥ 0", record["index"])
    _expect(status in STATUSES, where, "status", f"one of {', '.join(STATUSES)}", status)
    _expect(
        _is_int(record["attempts"]) and record["attempts"] >= 1, where, "attempts", "an integer ≥ 1", record["attempts"]
    )
    elapsed = record["elapsed_s"]
    _expect(
        elapsed is None or (isinstance(elapsed, (int, float)) and not isinstance(elapsed, bool) and elapsed >= 0),
        where,
        "elapsed_s",
        "a number ≥ 0 or null",
        elapsed,
    )
    _expect(
        record["worker"] is None or isinstance(record["worker"], str),
        where,
        "worker",
        "a string or null",
        record["worker"],
    )
    if status == "ok":
        _expect(error is None, where, "error", "null when the status is ok", error)
        return
    _expect(record["result"] is None, where, "result", "null when the status is not ok", record["result"])
    _expect(isinstance(error, dict), where, "error", "an object", error)
    _fields(error, ("type", "message", "traceback"), f"{where}: error", "batch error")
    for field in ("type", "message"):
        _expect(isinstance(error[field], str), where, f"error.{field}", "a string", error[field])
    _expect(
        error["traceback"] is None or isinstance(error["traceback"], str),
        where,
        "error.traceback",
        "a string or null",
        error["traceback"],
    )


def _read(handle, path):
    """(header, records, end) of the stream open at ``handle`` (read from its start): ``end`` is the
    offset past the last whole line, since a last line without its newline is a write cut short."""
    name = f"out={str(path)!r}"
    status = os.fstat(handle)
    if not stat.S_ISREG(status.st_mode):
        raise ValueError(f"{name}: not a regular file")
    os.lseek(handle, 0, os.SEEK_SET)
    header, records, end = None, [], 0
    with open(handle, "rb", closefd=False) as stream:
        for number in itertools.count(1):
            line = stream.readline(MAX_LINE_BYTES + 1)
            if len(line) > MAX_LINE_BYTES and not line.endswith(b"\n"):
                while line and not line.endswith(b"\n"):  # find where this long line ends
                    line = stream.readline(1 << 20)
                if line:
                    raise ValueError(f"{name}: line {number} is longer than {MAX_LINE_BYTES} bytes")
            if not line.endswith(b"\n"):
                break  # the end of the file, maybe after a write cut short
            end += len(line)
            where = f"{name}: line {number}"
            if number == 1:
                header = parse_json(line, where) if line.strip() else None
                _check_header(header, name)
            else:
                record = parse_json(line, where)
                _check_record(record, where, header["hash"])
                del record["digest"]
                records.append(record)
    if header is None:
        raise ValueError(f"{name}: not a batch stream (no header line)")
    return header, records, end


def _lock(handle, path):
    """Locks the open stream for this batch (released when ``handle`` is closed), or a ValueError."""
    try:
        import fcntl
    except ImportError:  # no advisory locks here
        return
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = _lock_holder(handle)
        raise ValueError(
            f"out={str(path)!r}: the stream is in use by another batch"
            f"{f' (pid {holder})' if holder else ''}; wait for it to end, or use another file"
        ) from None
    except OSError:  # a file system without locks
        pass


def _lock_holder(handle):
    """The process id holding a lock on the open file (from Linux's /proc/locks), or None."""
    status = os.fstat(handle)
    inode = f"{os.major(status.st_dev):02x}:{os.minor(status.st_dev):02x}:{status.st_ino}"
    try:
        with open("/proc/locks") as table:
            for line in table:
                fields = line.split()
                if "FLOCK" in fields and inode in fields and "->" not in fields:
                    return int(fields[fields.index(inode) - 1])
    except (OSError, ValueError):
        pass
    return None


class _Stream:
    """The JSON Lines file, locked for the batch: header on creation, one appended, flushed and
    fsync'ed line per record."""

    def __init__(self, path, header, resume):
        self.handle, self.finished = None, {}
        text = os.fspath(path) if isinstance(path, (str, os.PathLike)) else None
        if isinstance(text, str) and text.strip() and not os.path.lexists(Path(text).parent):
            try:  # as the atomic writes do
                Path(text).parent.mkdir(parents=True, exist_ok=True)
            except OSError as error:
                raise ValueError(
                    f"out={text!r}: cannot create its folder ({error.strerror or type(error).__name__})"
                ) from None
        self.path = check_output_path(path, "out")
        name = f"out={str(self.path)!r}"
        flags = os.O_RDWR | os.O_APPEND | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOFOLLOW", 0)
        try:
            try:
                self.handle = os.open(self.path, flags | os.O_CREAT | os.O_EXCL, 0o666)
                created = True
            except FileExistsError:
                if not resume:
                    raise ValueError(
                        f"{name}: the file exists; pass resume=True (--resume) to continue that "
                        "batch, or remove the file"
                    ) from None
                self.handle, created = os.open(self.path, flags | getattr(os, "O_NONBLOCK", 0)), False
            _lock(self.handle, self.path)  # before reading: a second batch must not read a stale set of runs
            if not created and os.fstat(self.handle).st_size == 0:
                created = True  # created by a batch killed before it wrote the header
            if created:
                self._write(json.dumps(header, allow_nan=False) + "\n")
            else:
                self._resume(header)
        except OSError as error:
            self.close()
            raise ValueError(
                f"{name}: cannot use it as the stream ({error.strerror or type(error).__name__})"
            ) from None
        except BaseException:
            self.close()
            raise

    def _resume(self, header):
        found, records, end = _read(self.handle, self.path)
        if found["hash"] != header["hash"]:
            differ = [field for field in ("name", "function", "parameters") if found[field] != header[field]]
            raise ValueError(
                f"out={str(self.path)!r}: written by another batch (its {' and '.join(differ)} differ: hash "
                f"{found['hash'][:12]}); this batch is {header['name']!r}, {header['function']!r}, "
                f"hash {header['hash'][:12]}"
            )
        if end < os.fstat(self.handle).st_size:
            os.ftruncate(self.handle, end)  # drop the cut-short line before appending
        self.finished = {record["key"]: record for record in records}

    def _write(self, text):
        data = memoryview(text.encode("utf-8"))
        while data:
            data = data[os.write(self.handle, data) :]
        os.fsync(self.handle)

    def append(self, line):
        try:
            self._write(line + "\n")
        except OSError as error:  # a full disk, a file system gone: the batch stops, the stream is resumable
            raise ValueError(
                f"out={str(self.path)!r}: could not append a record ({error.strerror or type(error).__name__}); "
                "the records before it are kept, and resume=True (--resume) continues from them"
            ) from None

    def close(self):
        if self.handle is not None:
            os.close(self.handle)
            self.handle = None


# --- executors -----------------------------------------------------------------------------------------


@contextlib.contextmanager
def dask_executor(scheduler, workers=None):
    """A `concurrent.futures.Executor` on Dask: ``"local"`` starts a `LocalCluster` of ``workers``
    processes (one thread each; default: the cores available) and closes it on exit; an address
    connects to that scheduler. Yields ``client.get_executor(pure=False)``; its client is
    ``executor._client``."""
    check_scheduler(scheduler)
    if scheduler is None:
        raise ValueError("scheduler=None: expected 'local' or a Dask scheduler address")
    workers = _check_count("workers", workers, 1)
    import dask
    from dask.distributed import Client, LocalCluster

    cluster = None
    if scheduler == "local":
        # A run whose worker dies is not retried by Dask (we retry it), and a worker holds only the
        # runs it is executing, so a worker's death is blamed on the run that caused it alone.
        with dask.config.set(
            {"distributed.scheduler.allowed-failures": 0, "distributed.scheduler.worker-saturation": 1.0}
        ):
            cluster = LocalCluster(
                n_workers=workers or available_cores(),
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",
                silence_logs=logging.ERROR,
            )  # any free port
        client = Client(cluster)
    else:
        _check_remote(scheduler, workers)
        try:
            client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S:g}s")
        except Exception as error:
            raise ValueError(
                f"scheduler={scheduler!r}: cannot connect to a Dask scheduler there ({_connect_problem(error)})"
            ) from None
    try:
        yield client.get_executor(pure=False)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _connect_problem(error):
    """The reason, in a few words, of a failure to connect to a scheduler."""
    text = " ".join(str(error).split())[:160]
    if isinstance(error, TimeoutError) and not text:
        return f"no answer within {CONNECT_TIMEOUT_S:g} s: nothing is listening, or it is not a Dask scheduler"
    if not isinstance(error, OSError):  # e.g. a MemoryError from reading another protocol's bytes as a frame size
        return f"it does not speak Dask's protocol ({type(error).__name__})"
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def _check_remote(scheduler, workers):
    """A ValueError unless ``scheduler`` (an address) answers as a Dask scheduler and ``workers`` is None."""
    if workers is not None:
        raise ValueError(
            f"workers={workers}: the scheduler {scheduler} has its own workers (start them with "
            "`dask worker ADDRESS`); pass workers only with scheduler='local'"
        )
    _probe_scheduler(scheduler)


def _probe_scheduler(scheduler):
    """Asks ``scheduler`` who it is, within `CONNECT_TIMEOUT_S` seconds all told; a ValueError naming
    it and the reason when nothing answers or the answer is not a Dask scheduler's. (A `Client` given a
    timeout can still hang long after it on a server that accepts the connection but does not speak
    Dask's protocol.)"""
    from distributed.comm import connect
    from distributed.security import Security

    security = Security().get_connection_args("client")  # from Dask's configuration, as a Client's (tls://)

    async def identity():
        comm = await connect(scheduler, timeout=CONNECT_TIMEOUT_S, **security)
        try:
            await comm.write({"op": "identity"})
            return await comm.read()
        finally:
            comm.abort()

    def ask():  # in a thread of its own, which has no event loop running
        import asyncio

        return asyncio.run(asyncio.wait_for(identity(), CONNECT_TIMEOUT_S))

    with cf.ThreadPoolExecutor(1, thread_name_prefix="dgmc-batch-probe") as pool:
        try:
            answer = pool.submit(ask).result()
        except Exception as error:
            raise ValueError(
                f"scheduler={scheduler!r}: cannot connect to a Dask scheduler there ({_connect_problem(error)})"
            ) from None
    if not (isinstance(answer, dict) and answer.get("type") == "Scheduler"):
        kind = answer.get("type") if isinstance(answer, dict) and isinstance(answer.get("type"), str) else None
        raise ValueError(
            f"scheduler={scheduler!r}: cannot connect to a Dask scheduler there (it answered as "
            f"{kind[:40]!r}, not as a scheduler)"
            if kind
            else f"scheduler={scheduler!r}: cannot connect to a Dask scheduler there (its answer is not a "
            "Dask scheduler's)"
        )


def _slots(executor):
    client = getattr(executor, "_client", None)
    if client is not None and hasattr(client, "nthreads"):
        return max(1, sum(client.nthreads().values()))
    return max(1, getattr(executor, "_max_workers", None) or available_cores())


def _start_method():
    methods = multiprocessing.get_all_start_methods()
    return "forkserver" if "forkserver" in methods else "spawn"


class _Run:
    __slots__ = ("index", "token", "pid", "deadline")

    def __init__(self, index, token):
        self.index, self.token, self.pid, self.deadline = index, token, None, None


class _LocalPool:
    """The default executor: a process pool that kills a run at its timeout and finds which run killed its worker."""

    def __init__(self, function, inputs, workers, timeout, retries, emit):
        self.function, self.inputs, self.workers, self.timeout, self.retries = (
            function,
            inputs,
            workers,
            timeout,
            retries,
        )
        self.emit, self.context = emit, multiprocessing.get_context(_start_method())
        self.tokens, self.pool, self.started, self.lifeline = itertools.count(), None, None, None
        self.pids = set()

    def _open(self):
        self.started = self.context.SimpleQueue()  # a new queue per pool: a killed writer may leave its lock taken
        # The workers get the read end; this process alone holds the write end (_die_with_the_batch).
        self.lifeline = self.context.Pipe(duplex=False)
        self.pool = cf.ProcessPoolExecutor(
            self.workers, mp_context=self.context, initializer=_init_worker, initargs=(self.started, self.lifeline[0])
        )
        self.pids = set()

    def _close(self, kill):
        if self.pool is None:
            return
        if kill:
            for process in list((getattr(self.pool, "_processes", None) or {}).values()):
                process.kill()
            for pid in self.pids:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
        self.pool.shutdown(wait=True, cancel_futures=True)
        self.started.close()
        for end in self.lifeline:
            end.close()
        self.pool = self.started = self.lifeline = None

    def run(self, todo):
        queue, suspects, crashes = collections.deque(todo), collections.deque(), collections.Counter()
        inflight = {}  # future → _Run
        by_token = {}
        try:
            while queue or suspects or inflight:
                if self.pool is None:
                    self._open()
                if suspects:  # after a worker died: one run at a time, until every suspect is cleared
                    batch = [suspects.popleft()] if not inflight else []
                else:  # two per worker, so a worker that finishes has its next run at hand
                    batch = [queue.popleft() for _ in range(min(len(queue), 2 * self.workers - len(inflight)))]
                for index in batch:
                    run = _Run(index, next(self.tokens))
                    future = self.pool.submit(_pool_task, self.function, self.inputs[index], run.token)
                    inflight[future], by_token[run.token] = run, run
                self._note_starts(by_token)
                done, _ = cf.wait(list(inflight), timeout=self._wait_time(inflight), return_when=cf.FIRST_COMPLETED)
                self._note_starts(by_token)
                alone = sum(run.pid is not None for run in inflight.values()) <= 1  # one run had started
                broken = killed = False
                for future in sorted(done, key=lambda future: inflight[future].token):  # in submission order
                    run = inflight.pop(future)
                    by_token.pop(run.token, None)
                    broken |= self._settle(future, run, crashes, queue, suspects, alone, by_us=False)
                now = time.monotonic()
                for future, run in list(inflight.items()):
                    if run.deadline is not None and now >= run.deadline and not future.done():
                        with contextlib.suppress(ProcessLookupError):
                            os.kill(run.pid, signal.SIGKILL)
                        del inflight[future]
                        by_token.pop(run.token, None)
                        killed = True
                        self.emit(
                            run.index,
                            _failure(
                                "timeout",
                                "Timeout",
                                f"ran longer than timeout={self.timeout:g} s; its worker process was killed",
                            ),
                            crashes[run.index] + 1,
                        )
                if broken or killed:
                    # The pool is broken: the runs still in flight end at once (BrokenProcessPool) or have
                    # just finished. Those we broke by a timeout's kill go again, uncounted.
                    cf.wait(list(inflight), timeout=60)
                    for future, run in list(inflight.items()):
                        by_token.pop(run.token, None)
                        self._settle(future, run, crashes, queue, suspects, alone, by_us=killed and not broken)
                    inflight.clear()
                    self._close(kill=True)
        except BaseException:
            self._close(kill=True)
            raise
        self._close(kill=False)

    def _note_starts(self, by_token):
        while not self.started.empty():
            token, pid, began = self.started.get()
            self.pids.add(pid)
            run = by_token.get(token)
            if run is not None:
                run.pid = pid
                run.deadline = began + self.timeout if self.timeout is not None else None

    def _wait_time(self, inflight):
        if self.timeout is None:
            return None
        deadlines = [run.deadline for run in inflight.values() if run.deadline is not None]
        wait = max(0.0, min(deadlines) - time.monotonic()) if deadlines else None
        if any(run.deadline is None for run in inflight.values()):
            wait = _POLL_S if wait is None else min(wait, _POLL_S)
        return wait

    def _settle(self, future, run, crashes, queue, suspects, alone, by_us):
        """Records a finished future, or queues its run again; True when the pool broke under it."""
        index = run.index
        if not future.done():  # did not end within a minute of its pool breaking
            future.cancel()
            error = cf.BrokenExecutor("the run did not end after its process pool broke")
        else:
            error = future.exception()
        if error is None:
            self.emit(index, future.result(), crashes[index] + 1)
            return False
        pool_broke = isinstance(error, cf.BrokenExecutor)
        if pool_broke and (by_us or run.pid is None):
            queue.appendleft(index)  # collateral of a timeout's kill, or never started: not this run's fault
            return True
        crashes[index] += 1
        if crashes[index] > self.retries and (alone or not pool_broke):
            self.emit(index, _failure("crash", type(error).__name__, str(error)), crashes[index])
        elif pool_broke:
            suspects.append(index)
        else:
            queue.appendleft(index)
        return pool_broke


class _DaskStarts:
    """Start notices of Dask runs: each run logs an event on a topic of its own batch when it starts."""

    def __init__(self, client):
        self.client, self.topic, self.events = client, f"dgmc-batch-{uuid.uuid4().hex}", collections.deque()
        client.subscribe_topic(self.topic, self._handle)
        self.restarts = []

    def _handle(self, event):
        self.events.append((event[1], time.monotonic()))

    def stop_worker(self, address):
        """Restarts the Dask worker at ``address`` through its nanny (in the background); what was done, in words."""
        try:
            workers = self.client.scheduler_info(n_workers=-1)["workers"]
        except TypeError:  # distributed before n_workers: all workers always
            workers = self.client.scheduler_info()["workers"]
        info = workers.get(address, {})
        if not info.get("nanny"):
            return f"its Dask worker {address} has no nanny to restart it, so the call goes on until it returns"
        restart = threading.Thread(
            target=self.client.restart_workers, args=([address],), kwargs={"raise_for_error": False}, daemon=True
        )
        restart.start()
        self.restarts.append(restart)
        return f"its Dask worker {address} was restarted to stop it"

    def close(self):
        for restart in self.restarts:
            restart.join(timeout=60)
        with contextlib.suppress(Exception):
            self.client.unsubscribe_topic(self.topic)


def _dask_client(executor):
    client = getattr(executor, "_client", None)
    return client if client is not None and hasattr(client, "subscribe_topic") else None


def _run_on_executor(executor, function, inputs, keys, todo, timeout, retries, emit):
    client = _dask_client(executor)
    starts = _DaskStarts(client) if client is not None and timeout is not None else None
    queue, crashes, inflight, by_token = collections.deque(todo), collections.Counter(), {}, {}
    exposed = set()  # runs in flight when we restarted a worker: their failure is not theirs
    tokens = itertools.count()
    slots, slots_read = _slots(executor), time.monotonic()
    try:
        while queue or inflight:
            if time.monotonic() - slots_read > _SLOTS_EVERY_S:
                slots, slots_read = _slots(executor), time.monotonic()
            # Without start notices a deadline is counted from the submission, so no run may wait for a slot.
            window = slots if timeout is not None and starts is None else 4 * slots
            while queue and len(inflight) < window:
                run = _Run(queue.popleft(), next(tokens))
                if timeout is not None and starts is None:
                    run.deadline = time.monotonic() + timeout
                future = executor.submit(
                    _executor_task,
                    function,
                    inputs[run.index],
                    keys[run.index],
                    crashes[run.index],
                    starts.topic if starts else None,
                    run.token,
                )
                inflight[future], by_token[run.token] = run, run
            if starts is not None:
                while starts.events:
                    notice, received = starts.events.popleft()
                    run = by_token.get(notice["token"])
                    if run is not None:
                        run.pid, run.deadline = notice["worker"], received + timeout  # pid holds the worker's address
            deadlines = [run.deadline for run in inflight.values() if run.deadline is not None]
            wait = max(0.0, min(deadlines) - time.monotonic()) if deadlines else _SLOTS_EVERY_S
            if starts is not None and any(run.deadline is None for run in inflight.values()):
                wait = min(wait, _POLL_S)
            done, _ = cf.wait(list(inflight), timeout=min(wait, _SLOTS_EVERY_S), return_when=cf.FIRST_COMPLETED)
            for future in sorted(done, key=lambda future: inflight[future].token):  # in submission order
                run = inflight.pop(future)
                by_token.pop(run.token, None)
                error = (
                    cf.CancelledError("the executor cancelled the run") if future.cancelled() else future.exception()
                )
                if error is None:
                    emit(run.index, future.result(), crashes[run.index] + 1)
                elif run.token in exposed:
                    queue.appendleft(run.index)  # lost with a worker we restarted: not counted
                else:
                    crashes[run.index] += 1
                    if crashes[run.index] > retries:
                        emit(run.index, _failure("crash", type(error).__name__, str(error)), crashes[run.index])
                    else:
                        queue.appendleft(run.index)
                exposed.discard(run.token)
            now = time.monotonic()
            for future, run in list(inflight.items()):
                if run.deadline is None or now < run.deadline or future.done():
                    continue
                future.cancel()
                del inflight[future]
                by_token.pop(run.token, None)
                if starts is not None:
                    done_about_it = starts.stop_worker(run.pid)
                    exposed.update(other.token for other in inflight.values() if other.pid in (None, run.pid))
                else:
                    done_about_it = "the task was cancelled, but a call already running is not interrupted"
                emit(
                    run.index,
                    _failure("timeout", "Timeout", f"ran longer than timeout={timeout:g} s; {done_about_it}"),
                    crashes[run.index] + 1,
                )
    finally:
        for future in inflight:
            future.cancel()
        if starts is not None:
            starts.close()


def _failure(status, kind, message):
    return {
        "status": status,
        "result": None,
        "error": {"type": kind, "message": message, "traceback": None},
        "elapsed_s": None,
        "worker": None,
    }


# --- the batch -----------------------------------------------------------------------------------------


def run_batch(
    function,
    inputs,
    *,
    keys=None,
    name=None,
    parameters=None,
    executor=None,
    scheduler=None,
    workers=None,
    out=None,
    resume=False,
    rerun_failed=False,
    timeout=None,
    retries=1,
    progress=True,
    on_record=None,
):
    """Maps ``function`` over ``inputs`` and returns one record per input, in input order (module docstring)."""
    inputs = list(inputs)
    keys = _keys(inputs, keys)
    timeout = _check_timeout(timeout)
    workers = _check_count("workers", workers, 1)
    retries = _check_count("retries", retries, 0)
    check_scheduler(scheduler)
    if executor is not None and scheduler is not None:
        raise ValueError(f"scheduler={scheduler!r}: pass either an executor or a scheduler, not both")
    if resume and out is None:
        raise ValueError("resume=True: there is nothing to resume without out (a stream file, --stream FILE.jsonl)")
    if executor is None and scheduler is None:
        try:
            pickle.dumps(function)
        except Exception as error:
            raise ValueError(
                f"function={function!r}: worker processes cannot import it; define it at module "
                f"level ({type(error).__name__}: {error})"
            ) from None
    if scheduler not in (None, "local"):
        _check_remote(
            scheduler, workers
        )  # before the stream is created: a scheduler that is not there is a bad argument
    header = make_header(name or _function_name(function), function, parameters)
    stream = _Stream(out, header, resume) if out is not None else None
    records = {}
    try:
        finished = stream.finished if stream is not None else {}
        todo = []
        for index, key in enumerate(keys):
            record = finished.get(key)
            if record is None or (rerun_failed and record["status"] != "ok"):
                todo.append(index)
            else:
                records[key] = record
        bar = _progress_bar(progress, len(keys), len(records), header["name"])
        failed = sum(record["status"] != "ok" for record in records.values())
        if on_record is not None:
            for key in keys:
                if key in records:
                    on_record(records[key])

        def line_of(record):
            """(the record as it will be read back, its stream line with its digest)."""
            record = json.loads(json.dumps(to_jsonable(record), allow_nan=False))
            return record, json.dumps({**record, "digest": record_digest(record, header["hash"])}, allow_nan=False)

        def emit(index, outcome, attempts):
            nonlocal failed
            record = {
                "key": keys[index],
                "index": index,
                "status": outcome["status"],
                "result": outcome["result"],
                "error": outcome["error"],
                "attempts": attempts,
                "elapsed_s": outcome["elapsed_s"],
                "worker": outcome["worker"],
            }
            record, line = line_of(record)
            if stream is not None and len(line.encode("utf-8")) > MAX_LINE_BYTES:
                record.update(
                    _failure(
                        "error",
                        "ResultTooLarge",
                        f"the record is longer than a stream line may be "
                        f"({MAX_LINE_BYTES} bytes); its result was dropped",
                    ),
                    attempts=attempts,
                )
                record["elapsed_s"], record["worker"] = outcome["elapsed_s"], outcome["worker"]
                record, line = line_of(record)
            if stream is not None:
                stream.append(line)
            records[keys[index]] = record
            failed += record["status"] != "ok"
            if bar is not None:
                bar.update(1)
                if failed:
                    bar.set_postfix(failed=failed, refresh=False)
            if on_record is not None:
                on_record(record)

        try:
            if not todo:
                pass
            elif executor is None and scheduler is None:
                _LocalPool(function, inputs, workers or available_cores(), timeout, retries, emit).run(todo)
            elif scheduler is not None:
                with dask_executor(scheduler, workers) as dask:
                    _run_on_executor(dask, function, inputs, keys, todo, timeout, retries, emit)
            else:
                if hasattr(executor, "get_executor") and not isinstance(executor, cf.Executor):  # a dask Client
                    executor = executor.get_executor(pure=False)
                _run_on_executor(executor, function, inputs, keys, todo, timeout, retries, emit)
        finally:
            if bar is not None:
                bar.close()
    finally:
        if stream is not None:
            stream.close()
    return [records[key] for key in keys]


def _progress_bar(progress, total, initial, name):
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=name, unit="run", file=sys.stderr, disable=None, dynamic_ncols=True)


# --- command-line options ------------------------------------------------------------------------------


_SHOWN = 40  # longest piece of a refused option value echoed


def _typed(text):
    text = str(text)
    return repr(text) if len(text) <= _SHOWN else repr(text[:_SHOWN]) + f"... ({len(text)} characters)"


def _option_type(name, parse, problem):
    """An argparse type: ``parse(text)``, then refused with one line (argparse's ``error:``, exit 2) when
    ``problem(value)`` says what is wrong; `run_batch` applies the same checks to its arguments."""

    def option(text):
        try:
            value = parse(text)
        except (TypeError, ValueError, OverflowError):
            value = None
        reason = problem(value) if value is not None else None
        if value is None or reason:
            raise argparse.ArgumentTypeError(f"{reason or 'expected ' + name}, got {_typed(text)}")
        return value

    option.__name__ = name
    return option


def _stream_file(text):
    try:
        check_output_path(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


def workers_option(text):
    """An argparse type: a number of worker processes, 1 to `WORKERS_PER_CORE` × `available_cores`."""
    return _option_type("an integer", lambda text: int(str(text).strip()), _workers_problem)(text)


def add_arguments(parser):
    """Adds --scheduler, --workers, --stream, --resume and --timeout to an argparse parser; a bad value
    is refused by the parser with one line naming the option."""
    group = parser.add_argument_group("batch runs (dgmc_drake.batch)")
    group.add_argument(
        "--scheduler",
        metavar="ADDRESS|local",
        default=None,
        type=_option_type("a scheduler", str, _scheduler_problem),
        help="run on Dask: 'local' starts a LocalCluster here; tcp://host:8786 uses a running "
        "scheduler (default: a local process pool)",
    )
    group.add_argument(
        "--workers",
        default=None,
        metavar="N",
        type=workers_option,
        help="processes of the local pool or the LocalCluster (default: the cores available; at "
        f"most {WORKERS_PER_CORE} per core)",
    )
    group.add_argument(
        "--stream",
        metavar="FILE.jsonl",
        default=None,
        type=_stream_file,
        help="write each run's record to this file as it finishes",
    )
    group.add_argument("--resume", action="store_true", help="continue --stream FILE, skipping the runs it holds")
    group.add_argument(
        "--timeout",
        default=None,
        metavar="S",
        type=_option_type("a number", float, _timeout_problem),
        help=f"seconds one run may take (at most {MAX_MAGNITUDE:g})",
    )


def options_of(options):
    """The `run_batch` keyword arguments of the options that `add_arguments` added."""
    return {
        "scheduler": options.scheduler,
        "workers": options.workers,
        "out": options.stream,
        "resume": options.resume,
        "timeout": options.timeout,
    }
