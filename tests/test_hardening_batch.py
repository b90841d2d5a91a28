"""dgmc_drake.batch under faults and bad input: the pool's processes die with the batch's process (even
by SIGKILL), a stream is locked by the batch that uses it, every line of a stream is checked before it
is trusted, and bad batch options are refused with one line."""

import argparse
import concurrent.futures as cf
import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import batch_tasks
import psutil
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dgmc_drake import batch
from dgmc_drake.batch import add_arguments, make_header, options_of, read_stream, run_batch

TESTS = Path(__file__).resolve().parent
ENVIRONMENT = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), *sys.path])}
SECRET = "s3cr3t-content"  # planted in bad lines: no message may show it


def key_of(item):
    return item["key"]


def start_batch(code, **values):
    """A Python process (a session of its own) running ``code``, formatted with ``values``."""
    return subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(code.format(**values))],
        env=ENVIRONMENT,
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def wait_for(condition, child, within=60.0):
    deadline = time.monotonic() + within
    while not condition():
        assert child.poll() is None, f"the batch ended early: {child.communicate()[1][-2000:]}"
        assert time.monotonic() < deadline, "timed out waiting for the batch"
        time.sleep(0.05)


def still_alive(processes):
    alive = []
    for process in processes:
        try:
            if process.status() != psutil.STATUS_ZOMBIE:
                alive.append(process)
        except psutil.NoSuchProcess:
            pass
    return alive


def all_gone(processes, within):
    deadline = time.monotonic() + within
    while still_alive(processes) and time.monotonic() < deadline:
        time.sleep(0.05)
    return [(p.pid, " ".join(p.cmdline())[:80]) for p in still_alive(processes)]


def kill_all(child, processes):
    with contextlib.suppress(ProcessLookupError):
        os.killpg(child.pid, signal.SIGKILL)
    for process in still_alive(processes):
        process.kill()
    child.communicate()


# --- the pool's processes die with the batch's process -------------------------------------------------

LONG_BATCH = """
import signal
signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a terminal: a shell's background job inherits \
SIGINT ignored
import batch_tasks
from dgmc_drake.batch import run_batch
items = [{{"key": "sleeps", "seed": 0, "log": {log!r}, "hang": 120}},
         {{"key": "holds-the-gil", "seed": 1, "log": {log!r}, "hold_gil": {hold_gil}}}]
run_batch(batch_tasks.work, items, keys=lambda item: item["key"], workers=2, progress=False)
"""


def _running_long_batch(tmp_path, hold_gil):
    """A batch process whose 2 workers are busy (one sleeping, the other in a C call holding the GIL
    if ``hold_gil``, else done), and all its descendants: the forkserver, the resource tracker and
    the workers."""
    log = tmp_path / "log.txt"
    child = start_batch(LONG_BATCH, log=str(log), hold_gil=hold_gil)
    wait_for(lambda: len(batch_tasks.logged_keys(log)) == 2, child)
    time.sleep(0.3)  # the GIL-holding call has begun
    family = psutil.Process(child.pid).children(recursive=True)
    workers = {int(pid) for _, pid in batch_tasks.logged_keys(log)}
    assert workers <= {p.pid for p in family} and len(family) >= 3
    return child, family


def test_sigkill_of_the_batch_process_ends_its_workers_forkserver_and_tracker(tmp_path):
    child, family = _running_long_batch(tmp_path, hold_gil=True)
    try:
        os.kill(child.pid, signal.SIGKILL)  # the batch's process alone, not its process group
        child.wait()
        assert all_gone(family, within=3.0) == []
    finally:
        kill_all(child, family)


def test_ctrl_c_and_completion_end_every_process(tmp_path):
    child, family = _running_long_batch(tmp_path, hold_gil=False)
    try:
        os.kill(child.pid, signal.SIGINT)
        assert child.wait(timeout=30) != 0
        assert all_gone(family, within=5.0) == []
    finally:
        kill_all(child, family)
    done = subprocess.run(
        [
            sys.executable,
            "-c",
            textwrap.dedent("""
        import psutil, batch_tasks
        from dgmc_drake.batch import run_batch
        run_batch(batch_tasks.work, [{"key": str(i), "seed": i} for i in range(4)], keys=lambda item: item["key"],
                  workers=2, progress=False)
        print(len([p for p in psutil.Process().children(recursive=True) if p.ppid() != psutil.Process().pid]))
        """),
        ],
        env=ENVIRONMENT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["0"]  # no worker left once run_batch returned


# --- the stream is locked ------------------------------------------------------------------------------

HOLDING_BATCH = """
import concurrent.futures as cf
import batch_tasks
from dgmc_drake.batch import run_batch
items = [{{"key": f"run-{{i}}", "seed": i, "log": {log!r}, "hang": 0 if i < 2 else 120}} for i in range(3)]
with cf.ThreadPoolExecutor(1) as executor:
    run_batch(batch_tasks.work, items, keys=lambda item: item["key"], executor=executor, out={out!r}, resume=True,
              progress=False)
"""


def test_a_second_batch_on_a_stream_in_use_is_refused_and_nothing_runs_twice(tmp_path):
    log, out = tmp_path / "log.txt", tmp_path / "s.jsonl"
    child = start_batch(HOLDING_BATCH, log=str(log), out=str(out))
    items = [{"key": f"run-{i}", "seed": i, "log": str(log), "hang": 0} for i in range(3)]
    try:
        # two runs recorded, the third hangs
        wait_for(lambda: len(batch_tasks.logged_keys(log)) == 3 and len(out.read_text().splitlines()) == 3, child)
        before = out.read_bytes()
        with cf.ThreadPoolExecutor(1) as executor:
            with pytest.raises(
                ValueError, match=rf"s\.jsonl': the stream is in use by another batch \(pid {child.pid}\)"
            ):
                run_batch(batch_tasks.work, items, keys=key_of, executor=executor, out=out, resume=True, progress=False)
        assert out.read_bytes() == before and len(batch_tasks.logged_keys(log)) == 3
    finally:
        os.killpg(child.pid, signal.SIGKILL)
        child.communicate()
    with cf.ThreadPoolExecutor(1) as executor:  # the lock died with its holder
        records = run_batch(
            batch_tasks.work, items, keys=key_of, executor=executor, out=out, resume=True, progress=False
        )
    assert [r["status"] for r in records] == ["ok"] * 3
    assert sorted(key for key, _ in batch_tasks.logged_keys(log)) == ["run-0", "run-1", "run-2", "run-2"]


def test_the_lock_is_released_when_a_batch_fails(tmp_path):
    out = tmp_path / "s.jsonl"
    items = [{"key": "a", "seed": 1}, {"key": "b", "seed": 2}]

    def refuse(record):
        raise KeyError("stop")

    with cf.ThreadPoolExecutor(1) as executor:
        with pytest.raises(KeyError):
            run_batch(
                batch_tasks.flaky, items, keys=key_of, executor=executor, out=out, on_record=refuse, progress=False
            )
        records = run_batch(
            batch_tasks.flaky, items, keys=key_of, executor=executor, out=out, resume=True, progress=False
        )
    assert [r["result"] for r in records] == [1, 2]


def test_an_empty_stream_left_by_a_kill_before_its_header_is_resumed_as_new(tmp_path):
    out = tmp_path / "s.jsonl"
    out.touch()
    with cf.ThreadPoolExecutor(1) as executor:
        records = run_batch(
            batch_tasks.flaky,
            [{"key": "a", "seed": 3}],
            keys=key_of,
            executor=executor,
            out=out,
            resume=True,
            progress=False,
        )
    assert records[0]["result"] == 3 and read_stream(out)[0]["format"] == batch.FORMAT


# --- every line of a stream is checked -----------------------------------------------------------------

HEADER = make_header("checked", batch_tasks.flaky, {"N": 8})
GOOD = {
    "key": "a",
    "index": 0,
    "status": "ok",
    "result": {"x": [1.5, 2]},
    "error": None,
    "attempts": 1,
    "elapsed_s": 0.25,
    "worker": "host:1",
}
FAILED = {
    **GOOD,
    "key": "b",
    "index": 1,
    "status": "error",
    "result": None,
    "error": {"type": "RuntimeError", "message": "no", "traceback": "..."},
}


def signed(record, header=HEADER):
    """``record`` with the digest the batch writes (when it has every field the digest covers)."""
    if not isinstance(record, dict) or "digest" in record or not set(batch.RECORD_FIELDS[:-1]) <= set(record):
        return record
    return {**record, "digest": batch.record_digest(record, header["hash"])}


def write_stream(path, header=HEADER, records=(GOOD, FAILED), tail="", sign=True):
    """A stream file of ``header`` and ``records`` (dicts, signed unless ``sign`` is false, or lines)."""
    lines = [header if isinstance(header, str) else json.dumps(header)]
    if sign and isinstance(header, dict) and isinstance(header.get("hash"), str):
        records = [signed(record, header) for record in records]
    lines += [record if isinstance(record, str) else json.dumps(record) for record in records]
    Path(path).write_bytes(("\n".join(lines) + "\n" + tail).encode("utf-8", "surrogateescape"))
    return path


def edited(record, **changes):
    return {
        **{k: v for k, v in record.items() if k not in changes or changes[k] is not ...},
        **{k: v for k, v in changes.items() if v is not ...},
    }


BAD_RECORDS = {  # case: (line 2's content, the field the message names)
    "no result": (edited(GOOD, result=...), "result: missing"),
    "no key": (edited(GOOD, key=...), "key: missing"),
    "unknown status": (edited(GOOD, status=SECRET), "status: expected one of ok, error, timeout, crash"),
    "index a string": (edited(GOOD, index=SECRET), "index: expected an integer ≥ 0, got a string"),
    "index a boolean": (edited(GOOD, index=True), "index: expected an integer ≥ 0, got a boolean"),
    "index negative": (edited(GOOD, index=-1), "index: expected an integer"),
    "key a number": (edited(GOOD, key=5), "key: expected a string, got a number"),
    "attempts zero": (edited(GOOD, attempts=0), "attempts: expected an integer ≥ 1"),
    "elapsed negative": (edited(GOOD, elapsed_s=-1.0), "elapsed_s: expected a number ≥ 0 or null"),
    "worker a list": (edited(GOOD, worker=[SECRET]), "worker: expected a string or null, got a list"),
    "ok with an error": (edited(GOOD, error={"type": SECRET}), "error: expected null when the status is ok"),
    "error without one": (edited(FAILED, error=None), "error: expected an object, got null"),
    "error with a result": (edited(FAILED, result=SECRET), "result: expected null when the status is not ok"),
    "error lacks message": (edited(FAILED, error={"type": "E", "traceback": None}), "error: message: missing"),
    "error type a number": (edited(FAILED, error={"type": 1, "message": "m", "traceback": None}), "error.type"),
    "extra field": (edited(GOOD, **{SECRET: 1}), "has 1 fields besides key, index"),
    "not an object": (json.dumps([SECRET]), "not a batch record (expected a JSON object, got a list)"),
    "not JSON": ('{"key": "' + SECRET, "is not valid JSON"),
    "NaN": (json.dumps(GOOD).replace("0.25", "NaN"), "holds NaN or Infinity"),
    "deeply nested": ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    "huge integer": (json.dumps(GOOD).replace("0.25", "9" * 5000), "holds an integer of more than 30 digits"),
    "not UTF-8": ('{"key": "\udcff' + SECRET + '"}', "not UTF-8 text"),
}


@pytest.mark.parametrize("case", list(BAD_RECORDS))
def test_a_bad_record_is_refused_naming_the_file_line_and_field(tmp_path, case):
    line, expected = BAD_RECORDS[case]
    path = write_stream(tmp_path / "bad.jsonl", records=(FAILED, line, GOOD))
    with pytest.raises(ValueError) as refused:
        read_stream(path)
    message = str(refused.value)
    assert "bad.jsonl': line 3" in message and expected in message
    assert SECRET not in message and "\n" not in message and len(message) < 300


BAD_HEADERS = {
    "edited, old hash": ({**HEADER, "parameters": {"N": 16}}, "line 1: hash: not the hash of the header's name"),
    "no hash": (edited(HEADER, hash=...), "line 1: hash: missing"),
    "hash a number": ({**HEADER, "hash": 7}, "line 1: hash: expected a string, got a number"),
    "parameters a list": ({**HEADER, "parameters": [SECRET]}, "line 1: parameters: expected an object, got a list"),
    "extra field": ({**HEADER, SECRET: 1}, "line 1: has 1 fields besides format"),
    "another format": (
        {**HEADER, "format": SECRET},
        "not a batch stream (its first line is not a dgmc-batch/1 header)",
    ),
    "not JSON": (SECRET, "line 1 is not valid JSON"),
    "parameters nested deeply": (
        '{"format": "dgmc-batch/1", "name": "n", "function": "f", "parameters": {"a": '
        + "[" * 600
        + "]" * 600
        + '}, "hash": "'
        + SECRET
        + '"}',
        "line 1: parameters: nested too deeply",
    ),
    "an empty file": ("", "not a batch stream"),
}


@pytest.mark.parametrize("case", list(BAD_HEADERS))
def test_a_bad_or_edited_header_is_refused(tmp_path, case):
    header, expected = BAD_HEADERS[case]
    path = tmp_path / "bad.jsonl"
    if header == "":
        path.write_bytes(b"")
    else:
        write_stream(path, header=header)
    with pytest.raises(ValueError) as refused:
        read_stream(path)
    assert expected in str(refused.value) and SECRET not in str(refused.value) and "bad.jsonl" in str(refused.value)


def test_resume_refuses_an_edited_header_without_showing_it(tmp_path):
    path = write_stream(tmp_path / "s.jsonl", header={**HEADER, "parameters": {"N": 8, "note": SECRET}})
    with pytest.raises(ValueError, match="line 1: hash: not the hash") as refused:
        run_batch(
            batch_tasks.flaky,
            [{"key": "a", "seed": 1}],
            keys=key_of,
            executor=cf.ThreadPoolExecutor(1),
            name="checked",
            parameters={"N": 8},
            out=path,
            resume=True,
            progress=False,
        )
    assert SECRET not in str(refused.value)
    other = make_header("checked", batch_tasks.flaky, {"N": 8, "note": SECRET})
    write_stream(path, header=other)
    with pytest.raises(ValueError, match=r"written by another batch \(its parameters differ: hash") as refused:
        run_batch(
            batch_tasks.flaky,
            [{"key": "a", "seed": 1}],
            keys=key_of,
            executor=cf.ThreadPoolExecutor(1),
            name="checked",
            parameters={"N": 8},
            out=path,
            resume=True,
            progress=False,
        )
    assert SECRET not in str(refused.value)


def test_only_a_cut_short_last_line_is_tolerated(tmp_path, monkeypatch):
    path = write_stream(tmp_path / "s.jsonl", tail='{"key": "c", "ind')
    assert [r["key"] for r in read_stream(path)[1]] == ["a", "b"]
    monkeypatch.setattr(batch, "MAX_LINE_BYTES", 300)
    write_stream(path, tail="[" * 1000)  # a cut-short last line longer than the limit: still a cut write
    assert [r["key"] for r in read_stream(path)[1]] == ["a", "b"]
    write_stream(path, records=(GOOD, {**FAILED, "result": None, "error": {**FAILED["error"], "traceback": "x" * 400}}))
    with pytest.raises(ValueError, match=r"s\.jsonl': line 3 is longer than 300 bytes"):
        read_stream(path)
    write_stream(path, records=(GOOD, "", FAILED))
    with pytest.raises(ValueError, match=r"line 3 is not valid JSON"):
        read_stream(path)


def test_a_record_longer_than_a_line_may_be_is_recorded_as_an_error(tmp_path, monkeypatch):
    monkeypatch.setattr(batch, "MAX_LINE_BYTES", 2000)
    out = tmp_path / "s.jsonl"
    items = [{"key": "small", "seed": 1}, {"key": "big", "seed": 2, "log": None, "sleep": 0, "pad": 1}]
    with cf.ThreadPoolExecutor(1) as executor:
        records = run_batch(batch_tasks.padded, items, keys=key_of, executor=executor, out=out, progress=False)
        assert [r["status"] for r in records] == ["ok", "error"]
        assert records[1]["error"]["type"] == "ResultTooLarge" and records[1]["result"] is None
        again = run_batch(
            batch_tasks.padded, items, keys=key_of, executor=executor, out=out, resume=True, progress=False
        )
    assert again == records


def test_a_full_disk_stops_the_batch_with_one_line_and_a_resumable_stream(tmp_path, monkeypatch):
    out = tmp_path / "s.jsonl"
    write = batch._Stream._write

    def full_after_the_first_record(stream, text):
        if not text.startswith('{"format"') and len(read_stream(out)[1]) >= 1:
            raise OSError(28, "No space left on device")
        write(stream, text)

    monkeypatch.setattr(batch._Stream, "_write", full_after_the_first_record)
    items = [{"key": "a", "seed": 1}, {"key": "b", "seed": 2}]
    with cf.ThreadPoolExecutor(1) as executor:
        with pytest.raises(
            ValueError,
            match=r"s\.jsonl': could not append a record \(No space left on device\); the "
            r"records before it are kept",
        ):
            run_batch(batch_tasks.flaky, items, keys=key_of, executor=executor, out=out, progress=False)
        monkeypatch.undo()
        records = run_batch(
            batch_tasks.flaky, items, keys=key_of, executor=executor, out=out, resume=True, progress=False
        )
    assert [r["result"] for r in records] == [1, 2] and len(read_stream(out)[1]) == 2


def test_a_stream_that_is_not_a_regular_file_is_refused_without_hanging(tmp_path):
    fifo = tmp_path / "pipe.jsonl"
    os.mkfifo(fifo)
    with pytest.raises(ValueError, match=r"pipe\.jsonl': not a regular file"):
        read_stream(fifo)
    with pytest.raises(ValueError, match=r"pipe\.jsonl'.*FIFO"):
        run_batch(batch_tasks.flaky, [{"key": "a", "seed": 1}], keys=key_of, out=fifo, resume=True, progress=False)
    with pytest.raises(ValueError, match=r"names a folder|is a directory"):
        run_batch(batch_tasks.flaky, [{"key": "a", "seed": 1}], keys=key_of, out=tmp_path, resume=True, progress=False)


JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3),
    max_leaves=8,
)


@settings(max_examples=80, deadline=None)
@given(field=st.sampled_from(batch.RECORD_FIELDS + ("extra",)), value=JSON)
def test_any_edit_of_a_record_is_refused_with_one_line(tmp_path_factory, field, value):
    original = signed(FAILED)
    changed = edited(original, **{field: value})
    path = write_stream(tmp_path_factory.mktemp("fuzz") / "s.jsonl", records=(changed,), sign=False)
    try:
        _, records = read_stream(path)
    except ValueError as error:
        assert "s.jsonl': line 2" in str(error) and "\n" not in str(error)
    else:  # only an edit that changes nothing is read
        assert json.dumps(changed, sort_keys=True) == json.dumps(original, sort_keys=True) and records == [FAILED]


# --- each record carries a digest ----------------------------------------------------------------------

FAILURE = {"status": "crash", "result": None, "error": {"type": "E", "message": "m", "traceback": None}}
EDITS = {  # case: changes of a record that keep it well-typed, so only the digest can tell
    "result": {"result": "garbage"},
    "status": FAILURE,
    "key": {"key": "other"},
    "index": {"index": 7},
    "attempts": {"attempts": 2},
    "elapsed_s": {"elapsed_s": 0.5},
    "worker": {"worker": "elsewhere:2"},
    "digest": {"digest": "0" * 64},
    "digest recomputed without the stream": None,
}


def _a_stream_of_the_batch(tmp_path, name="s.jsonl"):
    out = tmp_path / name
    items = [{"key": "a", "seed": 1}, {"key": "b", "seed": 2}]
    with cf.ThreadPoolExecutor(1) as executor:
        records = run_batch(batch_tasks.flaky, items, keys=key_of, executor=executor, out=out, progress=False)
    return out, items, records


def _rewrite_line(path, number, change):
    lines = Path(path).read_text().splitlines(keepends=True)
    lines[number - 1] = json.dumps(change(json.loads(lines[number - 1]))) + "\n"
    Path(path).write_text("".join(lines))


def test_records_are_written_with_a_digest_and_returned_without(tmp_path):
    out, items, records = _a_stream_of_the_batch(tmp_path)
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    header = lines[0]
    assert [list(line) for line in lines[1:]] == [list(batch.RECORD_FIELDS)] * 2
    assert all(line["digest"] == batch.record_digest(line, header["hash"]) for line in lines[1:])
    assert all("digest" not in record for record in records) and [r["result"] for r in records] == [1, 2]
    assert sorted(read_stream(out)[1], key=lambda record: record["index"]) == records
    with cf.ThreadPoolExecutor(1) as executor:  # an untouched stream resumes as before: nothing runs again
        again = run_batch(
            batch_tasks.flaky, items, keys=key_of, executor=executor, out=out, resume=True, progress=False
        )
    assert again == records and out.read_text().count("\n") == 3


def _edit(record, case):
    if EDITS[case] is not None:
        return {**record, **EDITS[case]}
    record = {**record, "result": 5}  # with a digest of its fields alone, as an editor might recompute it
    return {**record, "digest": batch._digest({field: record[field] for field in batch.RECORD_FIELDS[:-1]})}


@pytest.mark.parametrize("case", list(EDITS))
def test_an_edited_record_is_refused_on_read_and_on_resume(tmp_path, case):
    out, items, _ = _a_stream_of_the_batch(tmp_path)
    _rewrite_line(out, 3, lambda record: _edit(record, case))
    expected = r"s\.jsonl': line 3: digest: does not match the record: the record was changed after it was written"
    with pytest.raises(ValueError, match=expected) as refused:
        read_stream(out)
    assert (
        "\n" not in str(refused.value) and "garbage" not in str(refused.value) and "elsewhere" not in str(refused.value)
    )
    before = out.read_bytes()
    with cf.ThreadPoolExecutor(1) as executor, pytest.raises(ValueError, match=expected):
        run_batch(batch_tasks.flaky, items, keys=key_of, executor=executor, out=out, resume=True, progress=False)
    assert out.read_bytes() == before  # nothing appended, nothing cut


def test_a_record_moved_to_another_stream_is_refused(tmp_path):
    one, items, _ = _a_stream_of_the_batch(tmp_path, "one.jsonl")
    other = tmp_path / "other.jsonl"
    with cf.ThreadPoolExecutor(1) as executor:
        run_batch(
            batch_tasks.flaky, items[:1], keys=key_of, executor=executor, out=other, parameters={"N": 9}, progress=False
        )
    moved = one.read_text().splitlines(keepends=True)[2]  # b's record, in a stream of another batch
    with open(other, "a") as stream:
        stream.write(moved)
    with pytest.raises(ValueError, match=r"other\.jsonl': line 3: digest: does not match the record.*another stream"):
        read_stream(other)
    with cf.ThreadPoolExecutor(1) as executor, pytest.raises(ValueError, match=r"line 3: digest: does not match"):
        run_batch(
            batch_tasks.flaky,
            items,
            keys=key_of,
            executor=executor,
            out=other,
            parameters={"N": 9},
            resume=True,
            progress=False,
        )


def test_a_stream_without_record_digests_is_refused_saying_why(tmp_path):
    path = write_stream(tmp_path / "old.jsonl", sign=False)  # as the previous version wrote it
    expected = (
        r"old\.jsonl': line 2: digest: missing: the stream was written by an earlier version of dgmc_drake, "
        r"without record digests; start a new stream"
    )
    with pytest.raises(ValueError, match=expected):
        read_stream(path)
    with cf.ThreadPoolExecutor(1) as executor, pytest.raises(ValueError, match=expected):
        run_batch(
            batch_tasks.flaky,
            [{"key": "a", "seed": 1}],
            keys=key_of,
            executor=executor,
            name="checked",
            parameters={"N": 8},
            out=path,
            resume=True,
            progress=False,
        )
    header_only = write_stream(tmp_path / "header.jsonl", records=())  # no record to trust: resumes
    with cf.ThreadPoolExecutor(1) as executor:
        records = run_batch(
            batch_tasks.flaky,
            [{"key": "a", "seed": 1}],
            keys=key_of,
            executor=executor,
            name="checked",
            parameters={"N": 8},
            out=header_only,
            resume=True,
            progress=False,
        )
    assert [r["result"] for r in records] == [1]


def test_a_cut_short_last_record_of_a_batch_is_still_tolerated(tmp_path):
    out, items, records = _a_stream_of_the_batch(tmp_path)
    whole = out.read_bytes()
    out.write_bytes(whole[:-20])  # the last record's write cut short
    assert len(read_stream(out)[1]) == 1
    with cf.ThreadPoolExecutor(1) as executor:
        again = run_batch(
            batch_tasks.flaky, items, keys=key_of, executor=executor, out=out, resume=True, progress=False
        )
    assert [r["result"] for r in again] == [1, 2] and len(read_stream(out)[1]) == 2


# --- a scheduler that is not there ---------------------------------------------------------------------


def free_port():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@contextlib.contextmanager
def a_server(answer):
    """A TCP server on a free local port that is not Dask: it accepts and never answers (None), or sends ``answer``."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    held = []

    def serve():
        with contextlib.suppress(OSError):
            while True:
                connection, _ = server.accept()
                held.append(connection)
                if answer is not None:
                    connection.sendall(answer)

    threading.Thread(target=serve, daemon=True).start()
    try:
        yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    finally:
        server.close()
        for connection in held:
            connection.close()


def test_a_scheduler_that_cannot_be_reached_is_one_value_error(tmp_path, monkeypatch):
    monkeypatch.setattr(batch, "CONNECT_TIMEOUT_S", 1.0)
    out = tmp_path / "s.jsonl"
    nobody = f"tcp://127.0.0.1:{free_port()}"
    began = time.monotonic()
    with pytest.raises(ValueError) as refused:
        run_batch(batch_tasks.flaky, [{"key": "a", "seed": 1}], keys=key_of, scheduler=nobody, out=out, progress=False)
    assert time.monotonic() - began < 5
    message = str(refused.value)
    assert (
        message.startswith(f"scheduler={nobody!r}: cannot connect to a Dask scheduler there (") and "\n" not in message
    )
    assert not out.exists()  # refused before the stream was created
    with pytest.raises(ValueError, match=r"cannot connect to a Dask scheduler there"):
        with batch.dask_executor(nobody):
            pass
    for answer in (None, b"HTTP/1.0 400 Bad Request\r\n\r\n" * 4):  # a server that is not Dask
        with a_server(answer) as address:
            began = time.monotonic()
            with pytest.raises(
                ValueError, match=rf"^scheduler={address!r}: cannot connect to a Dask scheduler there \("
            ):
                with batch.dask_executor(address):
                    pass
            assert time.monotonic() - began < 5


def test_the_dgmc_command_exits_2_when_the_scheduler_is_not_there():
    began = time.monotonic()
    address = f"tcp://127.0.0.1:{free_port()}"
    done = subprocess.run(
        [sys.executable, "-m", "dgmc_drake.cli", "bench", "so3-monte-carlo", "--quick", "--scheduler", address],
        capture_output=True,
        text=True,
        timeout=120,
        env=ENVIRONMENT,
    )
    assert done.returncode == 2, done.stderr
    assert f"scheduler={address!r}: cannot connect to a Dask scheduler there" in done.stderr
    assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert time.monotonic() - began < batch.CONNECT_TIMEOUT_S + 5


# --- batch options -------------------------------------------------------------------------------------


def parser():
    made = argparse.ArgumentParser(prog="dgmc test")
    add_arguments(made)
    return made


@pytest.mark.parametrize(
    "arguments, expected",
    [
        (["--timeout", "nan"], "argument --timeout: expected a positive number of seconds, at most 1e+06, got 'nan'"),
        (["--timeout", "1e400"], "argument --timeout: expected a positive number of seconds"),
        (["--timeout", "1e300"], "argument --timeout: expected a positive number of seconds"),
        (["--timeout", "0"], "argument --timeout: expected a positive number"),
        (["--timeout", "-1"], "argument --timeout: expected a positive number"),
        (["--timeout", "soon"], "argument --timeout: expected a number, got 'soon'"),
        (["--workers", "0"], "argument --workers: expected an integer ≥ 1"),
        (["--workers", "100000"], f"argument --workers: expected an integer ≥ 1 and ≤ {4 * batch.available_cores()}"),
        (["--workers", "1.5"], "argument --workers: expected an integer, got '1.5'"),
        (["--workers", "9" * 5000], "argument --workers: expected an integer, got '9999"),
        (["--scheduler", "tcp:/nowhere"], "argument --scheduler: expected 'local'"),
        (["--stream", ""], "argument --stream: : the file name is empty"),
        (["--stream", "no/such/folder/s.jsonl"], "argument --stream: no/such/folder/s.jsonl: its folder"),
    ],
)
def test_bad_batch_options_are_refused_with_one_line_naming_the_option(capsys, arguments, expected):
    with pytest.raises(SystemExit) as exit:
        parser().parse_args(arguments)
    assert exit.value.code == 2
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert expected in error and len(error) < 300, error


def test_good_batch_options_become_run_batch_arguments(tmp_path):
    options = parser().parse_args(
        [
            "--workers",
            "2",
            "--timeout",
            "1.5",
            "--stream",
            str(tmp_path / "s.jsonl"),
            "--resume",
            "--scheduler",
            "local",
        ]
    )
    assert options_of(options) == {
        "scheduler": "local",
        "workers": 2,
        "out": str(tmp_path / "s.jsonl"),
        "resume": True,
        "timeout": 1.5,
    }


@pytest.mark.parametrize(
    "arguments, expected",
    [
        ({"timeout": float("nan")}, "timeout=nan: expected a positive number of seconds"),
        ({"timeout": float("inf")}, "timeout=inf: expected a positive number"),
        ({"timeout": 10**400}, "timeout=1000"),
        ({"timeout": 1e300}, "timeout=1e+300: expected a positive number of seconds, at most 1e+06"),
        ({"workers": 100_000}, "workers=100000: expected an integer ≥ 1 and ≤"),
        ({"workers": 0}, "workers=0: expected an integer ≥ 1"),
        ({"retries": -1}, "retries=-1: expected an integer ≥ 0"),
        ({"out": ""}, "out '': the file name is empty"),
    ],
)
def test_bad_run_batch_arguments_are_refused_before_any_run(tmp_path, arguments, expected):
    log = tmp_path / "log.txt"
    with pytest.raises(ValueError) as refused:
        run_batch(
            batch_tasks.work, [{"key": "a", "seed": 1, "log": str(log)}], keys=key_of, progress=False, **arguments
        )
    assert expected in str(refused.value) and "\n" not in str(refused.value)
    assert not log.exists()


def test_the_dgmc_command_exits_2_on_a_bad_batch_option():
    done = subprocess.run(
        [sys.executable, "-m", "dgmc_drake.cli", "bench", "so3-monte-carlo", "--timeout", "nan"],
        capture_output=True,
        text=True,
        timeout=120,
        env=ENVIRONMENT,
    )
    assert done.returncode == 2, done.stderr
    assert "--timeout" in done.stderr and "nan" in done.stderr and "Traceback" not in done.stderr
