"""Searching for a target with uncertain motion with several vehicles (thesis Sec. 4.5.3, Fig. 4.9–4.10).

The target's motion is known only as a set of Monte-Carlo particle trajectories (`TargetParticles`,
e.g. `northward_particles`: heading north at an uncertain speed, wandering sideways, going round the
obstacles). Each vehicle carries a circular field of view of radius R. A tree node holds the paths of
all the vehicles (joint nodes) and, for every particle trajectory j, a Kalman filter of a constant-
velocity target with white-noise acceleration that would be tracking the target if it moved as
particle j: it measures the target's relative position (Gaussian noise σ) whenever particle j is within
R of some vehicle. A filter's covariance depends only on when measurements happen, not on their values,
so the expected covariance over the particles is computed without simulating measurement noise.

Planning (`TargetSearchPlanner`) is RRT exploration (Fig. 4.2) over the joint nodes. The vehicles' paths are
sequences of library primitives of different durations, so a joint node's time is the earliest of its vehicles'
path ends: every extension moves the vehicle that lags (greedy sequencing towards a sample) and the filters advance
to the new joint time at the measurement interval. A fraction ``particle_samples`` of the samples are drawn from
the particle set itself: a particle j, the node whose lagging vehicle is nearest to where j is at that vehicle's
time, and as the target where j will be when the vehicle could get there (its distance over the top speed later).
Nodes are compared by the metric `cost` = time + w · mean_j √tr(P_j) (time and the expected estimate spread); the
best node is the one with the highest probability of detection (the fraction of particles seen at least once), ties
going to the earlier one.
"""

from dataclasses import dataclass, field

import numpy as np

from dgmc_drake import checks
from dgmc_drake.planning.anytime import AnytimePlanner, SearchImprovement


@dataclass(frozen=True)
class TargetParticles:
    """Particle trajectories of the target: ``positions`` (M, K, 2) at ``times`` (K,)."""

    times: np.ndarray
    positions: np.ndarray

    def __post_init__(self):
        times, positions = np.asarray(self.times, float), np.asarray(self.positions, float)
        if positions.ndim != 3 or positions.shape[0] < 1 or positions.shape[2] != 2:
            raise ValueError(f"particle set: positions must be (M ≥ 1, K, 2), got shape {positions.shape}")
        if times.ndim != 1 or len(times) != positions.shape[1] or len(times) < 2 or np.any(np.diff(times) <= 0):
            raise ValueError(
                f"particle set: times must be {positions.shape[1]} increasing values, "
                f"got {np.asarray(self.times).tolist()!r}"
            )
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "positions", positions)

    @property
    def count(self):
        return self.positions.shape[0]

    def at(self, t):
        """(M, 2) particle positions at time t (linear between samples, held at the ends)."""
        return np.stack([[np.interp(t, self.times, p[:, i]) for i in range(2)] for p in self.positions])


def northward_particles(
    obstacles, start, count=30, speed=(0.5, 0.1), wander=0.15, duration=80.0, dt=0.5, bounds=None, seed=0
):
    """``count`` particle trajectories from ``start`` heading north at a speed drawn from
    N(speed[0], speed[1]²) (clipped ≥ 0.05 m/s), with a sideways velocity that random-walks (σ ``wander``
    m/s per √s), sliding along obstacles (shapely polygons) they would enter; held at the bounds."""
    from shapely.geometry import Point
    from shapely.prepared import prep

    count = checks.positive_integer(count, "particle count")
    rng = np.random.default_rng(seed)
    blocked = [prep(o.buffer(0.3)) for o in obstacles]
    duration = checks.positive(duration, "duration")
    times = np.arange(0.0, duration + dt / 2, dt)
    if len(times) < 2:
        times = np.array([0.0, duration])
    out = np.zeros((count, len(times), 2))
    for m in range(count):
        p = np.asarray(start, float).copy()
        north = max(rng.normal(*speed), 0.05)
        side = 0.0
        out[m, 0] = p
        for k in range(1, len(times)):
            side = 0.9 * side + rng.normal(scale=wander * np.sqrt(dt))
            step = np.array([side, north]) * dt
            trial = p + step
            if any(b.contains(Point(*trial)) for b in blocked):
                # slide sideways round the obstacle, keeping the side it is already drifting to
                direction = np.sign(side) if side else (1.0 if rng.random() < 0.5 else -1.0)
                trial = p + np.array([direction * north * dt, 0.0])
                if any(b.contains(Point(*trial)) for b in blocked):
                    trial = p
            if bounds is not None:
                trial = np.clip(trial, bounds[0], bounds[1])
            p = trial
            out[m, k] = p
    return TargetParticles(times, out)


def _cv_matrices(dt, q):
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    G = np.array([[dt**2 / 2, 0], [0, dt**2 / 2], [dt, 0], [0, dt]])
    return F, q * G @ G.T


@dataclass
class SearchNode:
    poses: list
    trims: list
    ends: np.ndarray
    """Each vehicle's path end time."""
    time: float
    covariances: np.ndarray = field(repr=False)
    """(M, 4, 4) the particles' filter covariances at ``time``."""
    detected: np.ndarray = field(repr=False)
    """(M,) particles seen at least once by ``time``."""
    tails: list = field(repr=False, default_factory=list)
    """Per vehicle: (times, positions) of its path beyond ``time`` (already planned, not yet measured)."""
    parent: int = None
    vehicle: int = None
    edge: tuple = ()

    @property
    def probability(self):
        return float(self.detected.mean())


class TargetSearchPlanner(AnytimePlanner):
    """RRT over joint nodes of several vehicles searching for a target (module docstring).

    Args:
        library, world: the vehicles' `PrimitiveLibrary` (all vehicles alike) and the planar `SceneWorld`.
        starts: one start pose per vehicle (elements of G'); start_trim: their trim (default "rest").
        particles: `TargetParticles`. sensor_radius: R (m). horizon: s (default the particles' last time).
        noise: σ of the relative-position measurements (m). acceleration_noise: q of the constant-
        velocity model (m²/s³). initial_spread: (σ_position m, σ_velocity m/s) of the filters' prior.
        measurement_interval: s between measurements. particle_samples: share of samples drawn from
        the particles. covariance_weight: w of the metric. seed, margin, bounds: as `Planner`.
    """

    takes_cost_target = False

    def __init__(
        self,
        library,
        world,
        starts,
        particles,
        *,
        sensor_radius,
        horizon=None,
        start_trim="rest",
        noise=0.3,
        acceleration_noise=0.05,
        initial_spread=(3.0, 0.5),
        measurement_interval=0.5,
        particle_samples=0.3,
        covariance_weight=5.0,
        seed=0,
        margin=0.1,
        bounds=None,
        max_sequence=4,
    ):
        from dgmc_drake.planning.roadmap import GoalRegion, Planner

        if not isinstance(particles, TargetParticles):
            raise TypeError(f"particles must be a TargetParticles, got {type(particles).__name__}")
        starts = [np.asarray(s, float) for s in starts]
        if not starts:
            raise ValueError("give at least one vehicle start")
        self.sensor_radius = checks.positive(sensor_radius, "sensor_radius")
        self.noise = checks.positive(noise, "noise")
        self.dt = checks.positive(measurement_interval, "measurement_interval")
        self.horizon = float(particles.times[-1] if horizon is None else horizon)
        shortest = min(p.duration for p in library.primitives)
        if not self.horizon >= shortest:
            raise ValueError(f"horizon {self.horizon:g} s is shorter than the shortest primitive ({shortest:g} s)")
        self.particle_samples = checks.fraction(particle_samples, "particle_samples")
        self.covariance_weight = float(covariance_weight)
        self.particles = particles
        self.library, self.world, self.model = library, world, library.model
        dummy = GoalRegion(starts[0][:2, -1], 1.0, (start_trim,))
        self.bases = [
            Planner(
                library,
                world,
                s,
                dummy,
                start_trim=start_trim,
                seed=seed + 7919 * k,
                margin=margin,
                bounds=bounds,
                max_sequence=max_sequence,
                objective="time",
            )
            for k, s in enumerate(starts)
        ]
        self.rng = np.random.default_rng(seed)
        self.F, self.Q = _cv_matrices(self.dt, checks.positive(acceleration_noise, "acceleration_noise"))
        self.R = self.noise**2 * np.eye(2)
        self.H = np.eye(2, 4)
        sp, sv = initial_spread
        P0 = np.diag([sp**2, sp**2, sv**2, sv**2])
        M = particles.count
        here = [self.model.position(s) for s in starts]
        root = SearchNode(
            list(starts),
            [start_trim] * len(starts),
            np.zeros(len(starts)),
            0.0,
            np.tile(P0, (M, 1, 1)),
            np.zeros(M, bool),
            [(np.array([0.0]), np.array([p])) for p in here],
        )
        self._measure(root, 0.0, np.array(here))
        self.nodes = [root]
        self.best = 0
        self.history = [SearchImprovement(0.0, root.probability, root.time, 1)]
        self.iterations = 0

    # ---------------------------------------------------------------- filters
    def _measure(self, node, t, vehicle_positions):
        """The Kalman update at time t for the particles within R of a vehicle."""
        targets = self.particles.at(t)
        distance = np.linalg.norm(targets[:, None, :] - vehicle_positions[None, :, :], axis=-1)
        seen = np.any(distance <= self.sensor_radius, axis=1)
        if seen.any():
            P = node.covariances[seen]
            S = P[:, :2, :2] + self.R
            K = P[:, :, :2] @ np.linalg.inv(S)
            node.covariances[seen] = P - K @ P[:, :2, :]
            node.detected = node.detected | seen

    def _advance(self, node, until):
        """Predict and update the filters from node.time to ``until`` at the measurement interval, with
        the vehicles' positions from their tails."""
        t = node.time
        while t + self.dt <= until + 1e-9:
            t += self.dt
            node.covariances = self.F @ node.covariances @ self.F.T + self.Q
            positions = np.array([[np.interp(t, times, pos[:, i]) for i in range(2)] for times, pos in node.tails])
            self._measure(node, t, positions)
        node.time = t
        node.tails = [
            (times[times >= t - 1e-9], pos[times >= t - 1e-9])
            if len(times[times >= t - 1e-9])
            else (times[-1:], pos[-1:])
            for times, pos in node.tails
        ]

    def cost(self, node):
        """The metric: time + w · mean_j √tr(P_j)."""
        return node.time + self.covariance_weight * float(
            np.mean(np.sqrt(np.trace(node.covariances, axis1=1, axis2=2)))
        )

    # ---------------------------------------------------------------- the tree
    def step(self):
        from dgmc_drake.planning.roadmap import Node

        self.iterations += 1
        open_nodes = [k for k, n in enumerate(self.nodes) if n.time < self.horizon - 1e-9]
        if not open_nodes:
            return False
        lag = [int(np.argmin(self.nodes[k].ends)) for k in open_nodes]
        positions = np.array([self.model.position(self.nodes[k].poses[v]) for k, v in zip(open_nodes, lag)])
        if self.rng.random() < self.particle_samples:
            # a particle: the node whose lagging vehicle is nearest to where that particle is at the
            # vehicle's time, extended towards where the particle will be when the vehicle could get there
            j = self.rng.integers(self.particles.count)
            ends = np.array([self.nodes[k].ends[v] for k, v in zip(open_nodes, lag)])
            where = np.array(
                [
                    [np.interp(t, self.particles.times, self.particles.positions[j][:, i]) for i in range(2)]
                    for t in ends
                ]
            )
            gap = np.linalg.norm(where - positions, axis=1)
            choice = int(np.argmin(gap))
            arrive = ends[choice] + gap[choice] / max(self.bases[0]._speed, 1e-9)
            target = np.array(
                [np.interp(arrive, self.particles.times, self.particles.positions[j][:, i]) for i in range(2)]
            )
        else:
            target = self.rng.uniform(self.bases[0].lower, self.bases[0].upper)
            choice = int(np.argmin(np.linalg.norm(positions - target, axis=1)))
        index, v = open_nodes[choice], lag[choice]
        node = self.nodes[index]
        base = self.bases[v]
        sequence, pose, trim, _ = base.extend(Node(node.poses[v], node.trims[v], 0.0, node.ends[v]), target)
        if not sequence:
            return False
        # the new path piece's knots at the measurement interval
        model, library = self.model, self.library
        times, points, placed, t = [], [], node.poses[v], node.ends[v]
        for i in sequence:
            p = library.primitives[i]
            xy = model.position(model.configuration(model.place(placed, p.states)))
            times.append(t + model.h * np.arange(len(xy)))
            points.append(xy)
            placed, t = placed @ p.displacement, t + p.duration
        times, points = np.concatenate(times), np.concatenate(points)
        child = SearchNode(
            list(node.poses),
            list(node.trims),
            node.ends.copy(),
            node.time,
            node.covariances.copy(),
            node.detected.copy(),
            list(node.tails),
            index,
            v,
            tuple(sequence),
        )
        child.poses[v], child.trims[v], child.ends[v] = pose, trim, t
        old_t, old_p = node.tails[v]
        child.tails[v] = (np.concatenate([old_t, times[1:]]), np.concatenate([old_p, points[1:]]))
        self._advance(child, min(float(child.ends.min()), self.horizon))
        self.nodes.append(child)
        new = len(self.nodes) - 1
        best = self.nodes[self.best]
        if (child.probability, -child.time) > (best.probability, -best.time):
            self.best = new
            self.history.append(SearchImprovement(self._clock(), child.probability, child.time, len(self.nodes)))
            return True
        return False

    def result(self):
        """The best node: the largest probability of detection, then the earliest."""
        return self.nodes[self.best]

    def best_cost(self):
        return -self.nodes[self.best].probability

    def finished(self):
        """True once a node sees every particle."""
        return self.nodes[self.best].probability >= 1.0

    def plans(self, index=None):
        """One `Plan` per vehicle to a node (default the best)."""
        from dgmc_drake.planning.roadmap import Plan, edge_segments

        index = self.best if index is None else index
        # every joint node moved one vehicle: walk the chain once, keeping each vehicle's edges
        chain = []
        node = self.nodes[index]
        while node.parent is not None:
            chain.append(node)
            node = self.nodes[node.parent]
        segments = [[] for _ in self.bases]
        for node in reversed(chain):
            segments[node.vehicle] += edge_segments(
                self.library, self.nodes[node.parent].poses[node.vehicle], node.edge
            )
        return [Plan(self.library, s, 0.0, len(self.nodes), self.elapsed_s) for s in segments]
