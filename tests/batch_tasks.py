"""Task functions for tests/test_batch.py, in a module of their own so worker processes can import them.

Each input is a dict. ``log`` (a path) makes the task append its key and process id to that file when
it starts, so a test can count how often each run really ran, even in a worker that is killed.
"""

import os
import time

import numpy as np


def _log(item):
    if item.get("log"):
        with open(item["log"], "a") as stream:
            stream.write(f"{item['key']} {os.getpid()}\n")
            stream.flush()
            os.fsync(stream.fileno())


def work(item):
    """A small deterministic computation (an array result), after an optional sleep; ``raise``, ``exit``
    and ``hang`` make it fail in those ways; ``hold_gil`` keeps the GIL for minutes in one C call (as a
    long call into C++ may), so no other thread of its process runs meanwhile."""
    _log(item)
    if item.get("hold_gil"):
        sum(range(10**13))
    if item.get("hang"):
        time.sleep(item["hang"])
    if item.get("raise"):
        raise ArithmeticError(f"no answer for {item['key']}")
    if item.get("exit"):
        os._exit(3)
    time.sleep(item.get("sleep", 0.0))
    rng = np.random.default_rng(item["seed"])
    matrix = rng.standard_normal((4, 4))
    return {"eigenvalues": np.sort(np.linalg.eigvalsh(matrix + matrix.T)), "seed": item["seed"], "pid": os.getpid()}


def flaky(item):
    """Raises until the file ``raise_unless`` exists (a failure that a fix on disk cures)."""
    if item.get("raise_unless") and not os.path.exists(item["raise_unless"]):
        raise RuntimeError(f"{item['raise_unless']} is missing")
    return item["seed"]


def padded(item):
    """``seed``, with 10 kB of padding when ``pad`` is set (a result too long for a short stream line)."""
    return {"seed": item["seed"], "padding": "x" * 10_000 if item.get("pad") else ""}


def logged_keys(path):
    """[(key, pid)] in the order the runs started."""
    if not os.path.exists(path):
        return []
    return [tuple(line.split()) for line in open(path).read().splitlines()]
