"""Planning tasks beyond reaching a fixed goal (thesis Sec. 4.5).

`MovingGoal` and `InterceptPlanner` (Sec. 4.5.1, Fig. 4.7): the goal moves along a known trajectory
y(t) (piecewise linear through waypoints, held after the last); the vehicle must come within ``radius``
of y(t) at some time t, and the cost is that arrival time t_f. The roadmap is the `Planner`'s with the
time objective (each primitive costs its duration). Goal connection follows the thesis: from a node
at (t_k, x_k), the earliest goal stage l whose time t_l − t_k is a lower bound on the time to reach y_l
(the distance over the library's top speed) is extended towards with the greedy sequencing; if the
vehicle does not meet the goal on the way, l grows (by ``stage_step``, up to ``stage_tries`` times).
The meeting is looked for at every knot of every placed primitive, so a plan may end part-way through
its last primitive. The heuristic is the same lower bound: an admissible time-to-go.
"""

from dataclasses import dataclass

import numpy as np

from dgmc_drake import checks
from dgmc_drake.planning.roadmap import Planner


@dataclass(frozen=True)
class MovingGoal:
    """A goal moving through ``positions`` (K, d) at ``times`` (K,), linear in between and held after
    the last (as the scene format's waypoints); reached within ``radius``."""

    times: np.ndarray
    positions: np.ndarray
    radius: float

    def __post_init__(self):
        times = np.asarray(self.times, dtype=float)
        positions = np.asarray(self.positions, dtype=float)
        if times.ndim != 1 or len(times) < 1 or np.any(np.diff(times) <= 0) or not np.all(np.isfinite(times)):
            raise ValueError(
                f"moving goal: times must be a non-empty increasing list, got {np.asarray(self.times).tolist()!r}"
            )
        if positions.ndim != 2 or len(positions) != len(times) or not np.all(np.isfinite(positions)):
            raise ValueError(
                f"moving goal: positions must be one finite point per time ({len(times)}), got shape {positions.shape}"
            )
        checks.positive(self.radius, "goal radius")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)

    @classmethod
    def from_obstacle(cls, obstacle, radius, dimension=2):
        """The goal following a scene obstacle's waypoints (e.g. a display-only target with
        ``collide: false``): its shape's centre displaced along them."""
        if not obstacle.moving:
            raise ValueError(f"obstacle {obstacle.name!r} has no waypoints to follow")
        centre = np.asarray(obstacle.shape.position, float)
        positions = np.array([centre + obstacle.offset(t) for t in obstacle.times])
        return cls(obstacle.times, positions[:, :dimension], radius)

    def position(self, t):
        """y(t) for a time or an array of times."""
        t = np.asarray(t, dtype=float)
        return np.stack([np.interp(t, self.times, self.positions[:, i]) for i in range(self.positions.shape[1])], -1)

    @property
    def position_array(self):
        return self.positions


class InterceptPlanner(Planner):
    """The roadmap planner for a `MovingGoal` (module docstring): cost = arrival time.

    Args: as `Planner` (``goal`` a `MovingGoal`; ``start_trim`` default "rest"), plus
        horizon: the latest arrival considered, s (default: the goal's last waypoint time).
        stage_step: how far t_l moves on when an extension misses, s (default: the library's longest
            primitive's duration).
        stage_tries: extensions per goal connection.
    """

    def __init__(
        self, library, world, start, goal, *, start_trim="rest", horizon=None, stage_step=None, stage_tries=4, **options
    ):
        if not isinstance(goal, MovingGoal):
            raise TypeError(f"InterceptPlanner takes a MovingGoal, got {type(goal).__name__}")
        if goal.positions.shape[1] != library.model.dimension:
            raise ValueError(
                f"the goal moves in {goal.positions.shape[1]}-D, the vehicle's workspace is {library.model.dimension}-D"
            )
        self.moving_goal = goal
        self.horizon = float(goal.times[-1] if horizon is None else horizon)
        shortest = min(p.duration for p in library.primitives)
        if not self.horizon >= shortest:
            raise ValueError(f"horizon {self.horizon:g} s is shorter than the shortest primitive ({shortest:g} s)")
        longest = max(p.duration for p in library.primitives)
        self.stage_step = float(longest if stage_step is None else stage_step)
        self.stage_tries = checks.positive_integer(stage_tries, "stage_tries")
        # the base class needs a static goal for its sampler and stop tables: the goal's start
        from dgmc_drake.planning.roadmap import GoalRegion

        static = GoalRegion(goal.position(0.0), goal.radius, (start_trim,))
        options.setdefault("objective", "time")
        super().__init__(library, world, start, static, start_trim=start_trim, **options)
        self._grid = np.arange(0.0, self.horizon + library.model.h / 2, library.model.h)
        self._track = goal.position(self._grid)

    # ---------------------------------------------------------------- the time-to-go bound
    def _earliest(self, position, time):
        """The earliest grid time t ≥ time with |y(t) − x| − r ≤ v_max (t − time), or None within the horizon."""
        later = self._grid >= time - 1e-12
        gap = np.linalg.norm(self._track[later] - position, axis=-1) - self.moving_goal.radius
        ok = gap <= self._speed * (self._grid[later] - time) + 1e-9
        if not ok.any():
            return None
        return float(self._grid[later][np.argmax(ok)])

    def heuristic(self, positions, times=None):
        positions = np.atleast_2d(np.asarray(positions, dtype=float))
        times = (
            np.zeros(len(positions))
            if times is None
            else np.broadcast_to(np.asarray(times, dtype=float), (len(positions),))
        )
        out = []
        for p, t in zip(positions, times):
            t_l = self._earliest(p, t)
            out.append(np.inf if t_l is None else t_l - t)
        out = np.array(out)
        return out if out.shape != (1,) else out[0]

    def _sample(self):
        if self.rng.random() < self.goal_bias:  # a point of the goal's track
            return self._track[self.rng.integers(len(self._track))].copy()
        return self.rng.uniform(self.lower, self.upper)

    # ---------------------------------------------------------------- goal connection
    def _meeting(self, node, sequence):
        """(index into sequence, steps) of the first knot along the placed sequence within the goal's
        radius of y(t), or None."""
        model, library = self.model, self.library
        pose, t0 = node.pose, node.time
        for j, i in enumerate(sequence):
            p = library.primitives[i]
            positions = model.position(model.configuration(model.place(pose, p.states)))
            times = t0 + model.h * np.arange(len(positions))
            near = np.linalg.norm(positions - self.moving_goal.position(times), axis=-1) <= self.moving_goal.radius
            near &= times <= self.horizon + 1e-9
            near[0] = near[0] and j == 0
            if near.any():
                return j, int(np.argmax(near))
            pose, t0 = pose @ p.displacement, times[-1]
        return None

    def connect_goal(self, node):
        if node.time > self.horizon:
            return None
        here = self.model.position(node.pose)
        if np.linalg.norm(here - self.moving_goal.position(node.time)) <= self.moving_goal.radius:
            return [], 0.0, None
        t_l = self._earliest(here, node.time)
        for _ in range(self.stage_tries):
            if t_l is None or t_l > self.horizon:
                return None
            target = self.moving_goal.position(t_l)
            sequence, _, _, _ = self.extend(node, target)
            if sequence:
                met = self._meeting(node, sequence)
                if met is not None:
                    j, steps = met
                    kept = sequence[: j + 1]
                    whole = self.library.primitives[kept[-1]].steps
                    cost = float(sum(self._costs[i] for i in kept[:-1]) + steps * self.model.h)
                    return kept, cost, (None if steps == whole else steps)
            t_l += self.stage_step
        return None

    def arrival(self, plan):
        """(t_f, the miss |x(t_f) − y(t_f)|) of a plan, from its own knots."""
        times = plan.times
        positions = self.model.position(plan.configurations)
        return float(times[-1]), float(np.linalg.norm(positions[-1] - self.moving_goal.position(times[-1])))
