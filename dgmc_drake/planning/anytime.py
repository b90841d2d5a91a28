"""The planners' one interface (Ch. 4): an anytime tree grown by `AnytimePlanner.run` until a stop, with a
typed record of every improvement of its best result."""

import time
from typing import NamedTuple


class Improvement(NamedTuple):
    """A roadmap planner's new best path: when (s of `run`), its cost, and the tree's size."""

    time_s: float
    cost: float
    nodes: int


class CoverageImprovement(NamedTuple):
    """A coverage planner's new best node: when (s of `run`), the area it has covered (m²), the tree's size."""

    time_s: float
    area: float
    nodes: int


class SearchImprovement(NamedTuple):
    """A target-search planner's new best node: when (s of `run`), its probability of detection, the time
    by which it reaches it (s), and the tree's size."""

    time_s: float
    probability: float
    detection_time_s: float
    nodes: int


def iterate(step, count_nodes, time_budget=None, max_nodes=None, max_iterations=None, finished=None, improved=None):
    """The planners' loop: calls ``step()`` (True when it improved the best) until ``time_budget``
    seconds have passed, ``count_nodes()`` reaches ``max_nodes``, ``max_iterations`` steps are done or
    ``finished()``; ``improved()`` runs after every improving step."""
    if time_budget is not None and not time_budget > 0:
        raise ValueError(f"time_budget must be positive, got {time_budget!r}")
    began, count = time.perf_counter(), 0
    while not (
        time_budget is not None
        and time.perf_counter() - began >= time_budget
        or max_nodes is not None
        and count_nodes() >= max_nodes
        or max_iterations is not None
        and count >= max_iterations
        or finished is not None
        and finished()
    ):
        count += 1
        if step() and improved is not None:
            improved()


class AnytimePlanner:
    """Base of the planners: `run` grows the tree by `step` until a stop and returns `result()`; `history`
    lists every improvement (a typed tuple per planner); `elapsed_s` is the time spent in `run` so far.

    A subclass sets ``nodes`` and ``history`` and defines `step` (one iteration; True if the best
    improved), `result` and `best_cost` (lower is better: a path's cost, minus an area or a probability);
    `finished` may end a run early (a search that has seen every particle)."""

    _elapsed = 0.0
    _started = None
    takes_cost_target = True
    """Whether `run` takes ``cost_target`` (the roadmaps: a path cost to reach; not coverage or search, whose
    `best_cost` is minus an area or a probability)."""

    def step(self):
        """One iteration; True when it improved the best."""
        raise NotImplementedError

    def result(self):
        """What `run` returns: the planner's best so far."""
        raise NotImplementedError

    def best_cost(self):
        """The best result's cost, lower is better (inf before any)."""
        raise NotImplementedError

    def finished(self):
        """True when no further iteration can improve the best."""
        return False

    def run(self, time_budget=None, *, max_nodes=None, max_iterations=None, cost_target=None, callback=None):
        """Iterates until a stop: ``time_budget`` seconds (of this call), ``max_nodes`` nodes,
        ``max_iterations`` iterations or a best path cost ≤ ``cost_target`` (roadmaps only; at least one must
        be given), or `finished`. ``callback(planner)`` runs after every improvement. Returns `result()`."""
        if cost_target is not None and not self.takes_cost_target:
            raise ValueError(f"{type(self).__name__}.run takes no cost_target; stop it by time, nodes or iterations")
        if time_budget is None and cost_target is None and max_nodes is None and max_iterations is None:
            raise ValueError("give a stop: time_budget, cost_target, max_nodes or max_iterations")

        def done():
            return self.finished() or (cost_target is not None and self.best_cost() <= cost_target)

        self._started = time.perf_counter() - self._elapsed
        iterate(
            self.step,
            lambda: len(self.nodes),
            time_budget,
            max_nodes,
            max_iterations,
            done,
            None if callback is None else (lambda: callback(self)),
        )
        self._elapsed = self._clock()
        return self.result()

    def _clock(self):
        """Seconds of `run` so far (0 before the first)."""
        return time.perf_counter() - self._started if self._started is not None else 0.0

    @property
    def elapsed_s(self):
        """Seconds spent in `run`, over all calls."""
        return self._elapsed
