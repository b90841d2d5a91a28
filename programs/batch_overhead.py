"""Benchmark: what `dgmc_drake.batch` gains and costs, serial vs the local pool vs a Dask LocalCluster.

    dgmc bench batch-overhead [--solves 40] [--N 32] [--trivial 1000] [--workers 2] [--out FILE.json] [--quick]

Side by side in one run, on the same tasks:

- ``--solves`` SO(3) direct solves (our `DmocProblem` + SNOPT at ``--N``, random goals, seed 1; the
  Monte Carlo's `run_task`), run
  - serially in this process (after one warm-up solve);
  - by `run_batch` on its local process pool of ``--workers`` processes (a new pool, so its start
    and the workers' imports of Drake are in the time: what a user pays);
  - by `run_batch` on a Dask `LocalCluster` of ``--workers`` processes, once on the new cluster
    (the workers import Drake on their first run) and once more on the warm cluster; the cluster's
    own start is timed apart.
  Every mode must return the same costs, bit for bit (``same_results``); the speed-ups are serial
  wall time over each mode's. The median wall time of one call inside its worker (``median_call_s``)
  shows how much slower a solve runs beside another on shared cores.
- ``--trivial`` tasks that return their input, for the per-task overhead: the wall time per task of
  a batch, less its start-up (the median time of three batches of 2 × workers tasks; the local pool
  starts a new pool per batch), on the local pool and on the warm cluster, with and without a stream file (one write,
  flush and fsync per record). For scale, plain `client.map` + `gather` of the same tasks (Dask's own
  floor), and a serial loop.
"""

import tempfile
import time
from pathlib import Path

import numpy as np

from dgmc_drake import batch
from dgmc_drake.limits import MAX_SEGMENTS
from dgmc_drake.programs._options import bounded_int, count, workers

SUMMARY = "dgmc_drake.batch: speed-up of the local pool and a Dask LocalCluster over serial, per-task overhead"


def add_arguments(parser):
    parser.add_argument("--solves", type=count, default=40, help="SO(3) direct solves (default 40)")
    parser.add_argument("--N", type=bounded_int(4, MAX_SEGMENTS), default=32, help="their resolution (default 32)")
    parser.add_argument("--trivial", type=count, default=1000, help="trivial tasks for the overhead (default 1000)")
    parser.add_argument("--workers", type=workers, default=2, help="processes of the pool and the cluster (default 2)")


def trivial(item):
    """A task that does nothing: what remains of its time is the batch layer's."""
    return item


def _timed(function):
    began = time.perf_counter()
    value = function()
    return time.perf_counter() - began, value


def _costs(records):
    return [
        record["result"]["cost"] if record["status"] == "ok" and record["result"]["success"] else None
        for record in records
    ]


def _median_elapsed(records):
    """Median wall time of one call inside its worker: concurrent solves on shared cores are slower."""
    return float(np.median([record["elapsed_s"] for record in records]))


def bench(options):
    from dgmc_drake.programs import so3_monte_carlo as monte_carlo

    solves, N, count, workers = options.solves, options.N, options.trivial, options.workers
    if options.quick:
        solves, N, count = 4, 8, 40
    if count < 4 * workers:
        raise ValueError(f"--trivial {count}, --workers {workers}: expected trivial ≥ 4 × workers")
    tasks = [
        {"phase": "bench", "N": N, "goal_index": i, "method": "direct", "goal": goal.tolist()}
        for i, goal in enumerate(monte_carlo.goals(solves, 1))
    ]
    keys = [f"solve-{i}" for i in range(solves)]
    small = list(range(2 * workers))
    repeats = 1 if options.quick else 3
    print(
        f"batch-overhead: {solves} SO(3) direct solves at N = {N}, {count} trivial tasks, {workers} workers, "
        f"{batch.available_cores()} cores"
    )

    monte_carlo.run_task(tasks[0])  # warm-up: this process's first solve pays one-time costs
    serial_s, serial = _timed(lambda: [batch.call(monte_carlo.run_task, task) for task in tasks])
    costs = {"serial": [r["result"]["cost"] if r["result"]["success"] else None for r in serial]}
    elapsed = {"serial": _median_elapsed(serial)}
    pool_s, records = _timed(
        lambda: batch.run_batch(monte_carlo.run_task, tasks, keys=keys, workers=workers, progress=False)
    )
    costs["pool"], elapsed["pool"] = _costs(records), _median_elapsed(records)

    def pool_batch(items, out=None):
        return _timed(
            lambda: batch.run_batch(
                trivial, items, keys=[str(i) for i in items], workers=workers, out=out, progress=False
            )
        )[0]

    def dask_batch(executor, items, out=None):
        return _timed(
            lambda: batch.run_batch(
                trivial, items, keys=[str(i) for i in items], executor=executor, out=out, progress=False
            )
        )[0]

    items = list(range(count))
    with tempfile.TemporaryDirectory() as folder:
        streams = iter(Path(folder) / f"{i}.jsonl" for i in range(10))
        serial_trivial_s = _timed(lambda: [batch.call(trivial, item) for item in items])[0]
        pool_small_s = float(np.median([pool_batch(small) for _ in range(repeats)]))
        pool_trivial_s = pool_batch(items)
        pool_stream_s = pool_batch(items, next(streams))

        began = time.perf_counter()
        with batch.dask_executor("local", workers) as executor:
            cluster_start_s = time.perf_counter() - began
            cold_s, records = _timed(
                lambda: batch.run_batch(monte_carlo.run_task, tasks, keys=keys, executor=executor, progress=False)
            )
            costs["dask_cold"], elapsed["dask_cold"] = _costs(records), _median_elapsed(records)
            warm_s, records = _timed(
                lambda: batch.run_batch(monte_carlo.run_task, tasks, keys=keys, executor=executor, progress=False)
            )
            costs["dask_warm"], elapsed["dask_warm"] = _costs(records), _median_elapsed(records)
            dask_small_s = float(np.median([dask_batch(executor, small) for _ in range(repeats)]))
            dask_trivial_s = dask_batch(executor, items)
            dask_stream_s = dask_batch(executor, items, next(streams))
            client = executor._client
            raw_s = _timed(lambda: client.gather(client.map(trivial, items, pure=False)))[0]
            closing = time.perf_counter()
        cluster_close_s = time.perf_counter() - closing

    same = all(values == costs["serial"] for values in costs.values()) and None not in costs["serial"]
    per_task = {
        "serial": serial_trivial_s / count,
        "pool": (pool_trivial_s - pool_small_s) / (count - len(small)),
        "pool_stream": (pool_stream_s - pool_small_s) / (count - len(small)),
        "dask": (dask_trivial_s - dask_small_s) / (count - len(small)),
        "dask_stream": (dask_stream_s - dask_small_s) / (count - len(small)),
        "dask_client_map": raw_s / count,
    }
    modes = {"serial": serial_s, "pool": pool_s, "dask_cold": cold_s, "dask_warm": warm_s}
    speedups = {mode: serial_s / seconds for mode, seconds in modes.items()}
    labels = {
        "serial": "serial, this process",
        "pool": f"local pool, {workers} processes (new pool)",
        "dask_cold": f"LocalCluster, {workers} workers (new)",
        "dask_warm": f"LocalCluster, {workers} workers (warm)",
    }
    print(f"  {'mode':<40} {'wall':>8} {'speed-up':>9} {'one solve, median':>18}")
    for mode, seconds in modes.items():
        print(f"  {labels[mode]:<40} {seconds:>7.2f}s {speedups[mode]:>8.2f}x {1e3 * elapsed[mode]:>16.1f}ms")
    print(
        f"  same costs in every mode: {same}; LocalCluster start {cluster_start_s:.2f} s, "
        f"close {cluster_close_s:.2f} s; "
        f"local pool start-up (batch of {len(small)} trivial tasks) {pool_small_s:.2f} s"
    )
    print("  per trivial task: " + ", ".join(f"{name} {1e3 * seconds:.2f} ms" for name, seconds in per_task.items()))
    return {
        "benchmark": "batch-overhead",
        "quick": bool(options.quick),
        "cores": batch.available_cores(),
        "workers": workers,
        "solves": solves,
        "N": N,
        "trivial_tasks": count,
        "wall_s": modes,
        "speedup_vs_serial": speedups,
        "median_call_s": elapsed,
        "same_results": same,
        "cluster_start_s": cluster_start_s,
        "cluster_close_s": cluster_close_s,
        "pool_startup_s": pool_small_s,
        "per_task_overhead_s": per_task,
    }
