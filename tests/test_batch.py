"""dgmc_drake.batch: the local process pool and a 2-worker Dask LocalCluster give the serial results;
a killed batch resumes without repeating a finished run; errors, timeouts and crashes are recorded.

The tasks (tests/batch_tasks.py) log their key and process id when they start, so the tests count
how often each run really ran, and in which process."""

import concurrent.futures as cf
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import batch_tasks
import psutil
import pytest

from dgmc_drake.batch import dask_executor, read_stream, run_batch
from dgmc_drake.results import to_jsonable

TESTS = Path(__file__).resolve().parent


def key_of(item):
    return item["key"]


def make_items(count, log, **extra):
    return [{"key": f"run-{i}", "seed": i, "log": str(log), **extra} for i in range(count)]


def runs_of(log):
    """{key: [pid, ...]} in the order the runs started."""
    started = {}
    for key, pid in batch_tasks.logged_keys(log):
        started.setdefault(key, []).append(int(pid))
    return started


def alive(pid):
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def eventually_dead(pid, within=10.0):
    end = time.monotonic() + within
    while alive(pid) and time.monotonic() < end:
        time.sleep(0.05)
    return not alive(pid)


@pytest.fixture(scope="module")
def cluster():
    """A Dask LocalCluster of 2 worker processes (one thread each), shared by the tests of this file."""
    with dask_executor("local", workers=2) as executor:
        yield executor


@pytest.fixture(params=["pool", "dask"])
def backend(request):
    """run_batch's keyword arguments for the local pool (2 processes) or the shared LocalCluster."""
    if request.param == "pool":
        return {"workers": 2}
    return {"executor": request.getfixturevalue("cluster")}


def test_local_pool_and_dask_cluster_give_the_serial_results(tmp_path, cluster):
    items = make_items(8, tmp_path / "log.txt", sleep=0.1)
    serial = [to_jsonable(batch_tasks.work(item)) for item in items]
    pool = run_batch(batch_tasks.work, items, keys=key_of, workers=2, out=tmp_path / "pool.jsonl", progress=False)
    dask = run_batch(
        batch_tasks.work, items, keys=key_of, executor=cluster, out=tmp_path / "dask.jsonl", progress=False
    )
    for records in (pool, dask):
        assert [r["key"] for r in records] == [item["key"] for item in items]
        assert [r["status"] for r in records] == ["ok"] * 8
        for record, expected in zip(records, serial):
            assert record["result"]["seed"] == expected["seed"]
            assert record["result"]["eigenvalues"] == expected["eigenvalues"]  # bit for bit, through JSON
        pids = {r["result"]["pid"] for r in records}
        assert len(pids) == 2 and os.getpid() not in pids  # two worker processes, not this one
    # The records returned are the stream's, and the stream says which batch wrote it.
    header, streamed = read_stream(tmp_path / "pool.jsonl")
    assert header["format"] == "dgmc-batch/1" and header["function"] == "batch_tasks:work"
    assert sorted(streamed, key=lambda r: r["index"]) == pool


KILLED_BATCH = """
import sys
import batch_tasks
from dgmc_drake.batch import run_batch
items = [{{"key": f"run-{{i}}", "seed": i, "log": {log!r}, "sleep": 0.15}} for i in range(30)]
run_batch(batch_tasks.work, items, keys=lambda item: item["key"], workers=2, out={out!r}, progress=False,
          parameters={{"count": 30}})
"""


def test_killed_batch_resumes_without_repeating_a_finished_run(tmp_path):
    log, out = tmp_path / "log.txt", tmp_path / "stream.jsonl"
    environment = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), *sys.path])}
    child = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(KILLED_BATCH.format(log=str(log), out=str(out)))],
        env=environment,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 60
        while (not out.exists() or len(out.read_text().splitlines()) < 1 + 6) and time.monotonic() < deadline:
            assert child.poll() is None, "the batch ended before it was killed"
            time.sleep(0.05)
    finally:
        os.killpg(child.pid, signal.SIGKILL)  # the batch and its pool's processes
        child.wait()
    _, before = read_stream(out)
    finished = {record["key"] for record in before}
    assert 6 <= len(finished) < 30
    with open(out, "a") as stream:
        stream.write('{"key": "run-29", "index": 29, "sta')  # a record cut short by the kill
    started_before = len(batch_tasks.logged_keys(log))

    items = [{"key": f"run-{i}", "seed": i, "log": str(log), "sleep": 0.15} for i in range(30)]
    records = run_batch(
        batch_tasks.work, items, keys=key_of, workers=2, out=out, resume=True, progress=False, parameters={"count": 30}
    )
    rerun = [key for key, _ in batch_tasks.logged_keys(log)[started_before:]]
    assert not set(rerun) & finished  # no finished run ran again
    assert set(rerun) == {f"run-{i}" for i in range(30)} - finished  # and every other one did
    assert [r["status"] for r in records] == ["ok"] * 30
    assert [r for r in records if r["key"] in finished] == [r for r in sorted(before, key=lambda r: r["index"])]
    _, after = read_stream(out)  # the cut line is gone; each run recorded once
    assert sorted(r["key"] for r in after) == sorted(f"run-{i}" for i in range(30))
    assert out.read_text().endswith("}\n")


def test_a_run_that_raises_is_recorded_with_its_error(tmp_path, backend):
    items = make_items(4, tmp_path / "log.txt")
    items[1]["raise"] = True
    records = run_batch(batch_tasks.work, items, keys=key_of, out=tmp_path / "s.jsonl", progress=False, **backend)
    assert [r["status"] for r in records] == ["ok", "error", "ok", "ok"]
    error = records[1]["error"]
    assert error["type"] == "ArithmeticError" and error["message"] == "no answer for run-1"
    assert "batch_tasks.py" in error["traceback"] and records[1]["result"] is None
    assert len(runs_of(tmp_path / "log.txt")["run-1"]) == 1  # an error is not retried
    _, streamed = read_stream(tmp_path / "s.jsonl")
    assert next(r for r in streamed if r["key"] == "run-1") == records[1]


def test_a_timeout_kills_the_run_in_the_local_pool(tmp_path):
    log = tmp_path / "log.txt"
    items = make_items(5, log, sleep=0.1)
    items[0]["hang"] = 60
    began = time.perf_counter()
    records = run_batch(batch_tasks.work, items, keys=key_of, workers=2, timeout=1.5, progress=False)
    assert time.perf_counter() - began < 20
    assert [r["status"] for r in records] == ["timeout", "ok", "ok", "ok", "ok"]
    assert "timeout=1.5 s" in records[0]["error"]["message"] and "killed" in records[0]["error"]["message"]
    [pid] = runs_of(log)["run-0"]
    assert eventually_dead(pid)  # stopped, not left running


def test_a_timeout_on_dask_restarts_its_worker(tmp_path, cluster):
    log = tmp_path / "log.txt"
    items = make_items(3, log, sleep=0.1)
    items[0]["hang"] = 60
    records = run_batch(batch_tasks.work, items, keys=key_of, executor=cluster, timeout=1.5, progress=False)
    assert [r["status"] for r in records] == ["timeout", "ok", "ok"]
    assert "was restarted to stop it" in records[0]["error"]["message"]
    [pid] = runs_of(log)["run-0"]
    assert eventually_dead(pid)


def test_a_crash_is_retried_once_then_recorded(tmp_path, backend):
    log = tmp_path / "log.txt"
    items = make_items(4, log, sleep=0.1)
    items[2]["exit"] = True  # os._exit(3): the worker process dies
    records = run_batch(batch_tasks.work, items, keys=key_of, progress=False, **backend)
    assert [r["status"] for r in records] == ["ok", "ok", "crash", "ok"]
    assert records[2]["attempts"] == 2 and len(runs_of(log)["run-2"]) == 2
    assert records[2]["error"]["type"] in ("BrokenProcessPool", "KilledWorker")


def test_a_crash_is_not_blamed_on_runs_that_had_not_started(tmp_path):
    log = tmp_path / "log.txt"
    items = make_items(4, log, sleep=0.05)
    items[0]["exit"] = True  # one worker: the other three wait in the pool's queue when it dies
    records = run_batch(batch_tasks.work, items, keys=key_of, workers=1, progress=False)
    assert [(r["status"], r["attempts"]) for r in records] == [("crash", 2), ("ok", 1), ("ok", 1), ("ok", 1)]
    assert {key: len(pids) for key, pids in runs_of(log).items()} == {"run-0": 2, "run-1": 1, "run-2": 1, "run-3": 1}


def test_resume_skips_failed_runs_unless_asked_to_rerun_them(tmp_path):
    fixed = tmp_path / "fixed"
    items = [{"key": "a", "seed": 1}, {"key": "b", "seed": 2, "raise_unless": str(fixed)}]
    out = tmp_path / "s.jsonl"
    with cf.ThreadPoolExecutor(2) as executor:
        first = run_batch(batch_tasks.flaky, items, executor=executor, out=out, progress=False)
        assert [r["status"] for r in first] == ["ok", "error"]
        assert first[0]["key"] == json.dumps(items[0], sort_keys=True, separators=(",", ":"))  # the default key
        fixed.touch()
        again = run_batch(batch_tasks.flaky, items, executor=executor, out=out, resume=True, progress=False)
        assert again == first  # nothing ran: both runs are recorded
        rerun = run_batch(
            batch_tasks.flaky, items, executor=executor, out=out, resume=True, rerun_failed=True, progress=False
        )
    assert [r["status"] for r in rerun] == ["ok", "ok"] and rerun[0] == first[0]
    _, streamed = read_stream(out)
    # the two first runs may finish in either order; the failed key's records are error, then ok
    assert sorted(r["status"] for r in streamed) == ["error", "ok", "ok"]
    assert [r["status"] for r in streamed if r["key"] == first[1]["key"]] == ["error", "ok"]


def test_bad_arguments_name_the_field_and_the_value(tmp_path):
    items = make_items(2, tmp_path / "log.txt")
    with pytest.raises(ValueError, match=r"timeout=-1: expected a positive number"):
        run_batch(batch_tasks.work, items, keys=key_of, timeout=-1)
    with pytest.raises(ValueError, match=r"scheduler='tcp:/nowhere': expected 'local'"):
        run_batch(batch_tasks.work, items, keys=key_of, scheduler="tcp:/nowhere")
    with pytest.raises(ValueError, match=r"workers=0: expected an integer ≥ 1"):
        run_batch(batch_tasks.work, items, keys=key_of, workers=0)
    with pytest.raises(ValueError, match=r"duplicate keys \['same'\]"):
        run_batch(batch_tasks.work, items, keys=["same", "same"])
    with pytest.raises(ValueError, match=r"resume=True: there is nothing to resume without out"):
        run_batch(batch_tasks.work, items, keys=key_of, resume=True)
    with pytest.raises(ValueError, match=r"define it at module level"):
        run_batch(lambda item: item, items, keys=key_of)
    out = tmp_path / "s.jsonl"
    with cf.ThreadPoolExecutor(1) as executor:
        run_batch(batch_tasks.work, items, keys=key_of, executor=executor, out=out, parameters={"N": 8}, progress=False)
        with pytest.raises(ValueError, match=r"s\.jsonl': the file exists; pass resume=True"):
            run_batch(batch_tasks.work, items, keys=key_of, executor=executor, out=out, parameters={"N": 8})
        with pytest.raises(ValueError, match=r"s\.jsonl': written by another batch .*hash"):
            run_batch(
                batch_tasks.work, items, keys=key_of, executor=executor, out=out, parameters={"N": 16}, resume=True
            )
    (tmp_path / "other.jsonl").write_text('{"not": "a header"}\n')
    with pytest.raises(ValueError, match=r"other\.jsonl': not a batch stream"):
        run_batch(batch_tasks.work, items, keys=key_of, out=tmp_path / "other.jsonl", resume=True)


def test_batch_overhead_benchmark_quick(tmp_path):
    from dgmc_drake.cli import main

    out = tmp_path / "overhead.json"
    assert main(["bench", "batch-overhead", "--quick", "--out", str(out)]) == 0
    table = json.loads(out.read_text())
    assert table["same_results"] is True  # serial, pool and cluster solved to the same costs
    assert set(table["speedup_vs_serial"]) == {"serial", "pool", "dask_cold", "dask_warm"}
    assert table["speedup_vs_serial"]["serial"] == 1.0 and min(table["wall_s"].values()) > 0
    assert table["per_task_overhead_s"]["dask_client_map"] > 0 and table["cluster_start_s"] > 0
