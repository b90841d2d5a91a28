"""A helicopter with uncertain dynamics that localises from beacons: covariance along paths, collision
risk near the terrain, a risk-aware roadmap and its Monte-Carlo check (thesis Sec. 4.6, Fig. 4.11–4.12).

Model (`UncertaintyModel`). An external force w_k ~ N(0, Σ_w) per unit mass (wind, m/s²), held over each
step h, disturbs the helicopter. It has no GPS: it measures its position only from the scene's beacons
(`dgmc_drake.geometry.Beacon`), each heard within its range, with noise σ(d) = noise + noise_slope·d at
distance d. A feedback law tracks the nominal primitive path on the estimated state (open loop the
helicopter drifts away in seconds). For planning the translational motion is linearised: the position
and velocity x = (p, v) form a double integrator x_{k+1} = A x_k + B (a_k + w_k), A = [[I, hI], [0, I]],
B = [[h²/2 I], [h I]], whose acceleration a_k an inner attitude loop is assumed to realise; the tracking
law is a_k = a_k^nom − L(x̂_k − x_k^nom), L = [k_p I, k_d I]; the estimator x̂ is a Kalman filter of the
same model updated at every knot from the beacons heard at the nominal position (several beacons
combine to one position measurement with information Σ_i σ_i⁻²).

Covariance (`propagate`). With the tracking error e = x − x^nom and the estimation error ε = x − x̂, the
control's correction is −L(e − ε), so per step (LQG covariance propagation, exact for this linear model)

    e⁺ = (A − BL) e + BL ε + B w,   ε⁻ = A ε + B w,   ε⁺ = (I − KH) ε⁻ − K ν,

with H = [I 0], K the Kalman gain from the filter's covariance Σ_εε (the filter is matched, so its own
covariance is the true one of ε) and ν the measurement noise. The joint 12×12 covariance Σ of (e, ε) is
carried along every path; the vehicle's position covariance is Σ_ee[:3, :3]. The gains depend only on
the nominal path, so Σ is deterministic and can be carried in roadmap nodes.

Risk (`RiskMap`). At a knot with clearance d to the terrain (a Euclidean distance field of the terrain
solid on a grid, accurate to about a voxel, minus the vehicle's bounding radius) along the field's
normal n, the probability of terrain contact is 1 − Φ(d/σ_n), σ_n² = nᵀΣ_pos n. With the exact
clearance a path's collision probability would lie between the largest knot's and their sum (the union
bound; neighbouring knots' errors are strongly correlated, so the sum overestimates). The bounding-ball
clearance is smaller than the vehicle's real one (most of all below its flat rotor), so both figures
lean to the cautious side: near the ground even the largest knot's may exceed the true probability.
The risk looks one way, along the normal to the nearest terrain: between two walls (a narrow gap) the
far wall's share is left out, up to half the probability when both are equally near, and on the gap's
centre plane the field's normal is ill-defined.

Planning (`RiskPlanner`). The cost is length + w·(union bound); it depends on the path so far through
Σ, so every node carries its Σ (like the per-node filters of `search.TargetSearchPlanner`) and the
ImproveCost cells also separate nodes by their position spread (half-octave classes of the largest
position standard deviation): a costlier node with a much smaller covariance is not discarded.

Monte Carlo (`monte_carlo`, the independent check). Many runs of the disturbed closed loop with sampled
forces and sampled beacon measurements (heard by the *true* position, with the noise of the true
distance; each run's filter uses its own estimate's distances), the same filter equations and the same
tracking law; a run collides when any vertex of the vehicle geometry, at the run's attitude and
position, lies below the terrain surface (the heightmap itself, not the distance field): a ridge that
pokes up between the vertices (under the fuselage's bottom face, inside the rotor's 16-gon) is missed,
so the count leans low by contacts of that kind. The truth
(``dynamics``) is either

- ``"helicopter"``: the full `Helicopter` integrator (`Helicopter.step_batch`, all runs at once), the
  sampled force per unit mass acting as a world force over each step (`Helicopter.world_force_model`),
  closed round `dgmc_drake.vehicles.helicopter_control.HelicopterTracker`: the tracking law's
  a_k − a_k^nom = −L(x̂_k − x_k^nom) is the commanded acceleration correction, a geometric attitude loop
  turns it into rotor thrust and body moment, the exact rotor control-map inverse into the four
  controls, fed forward with the path's nominal controls (with no disturbance the closed loop flies the
  nominal path exactly). The attitude is taken as measured; the filter is the translational one above
  (the estimator design), the truth is the helicopter; or
- ``"translational"``: the linear model the covariance is propagated with (the vehicle at the nominal
  attitude): the check of the propagation itself.

Both draw the same random numbers in the same order, so runs with one seed differ only by the truth
model; the tests bound how far the helicopter's position spread departs from the linear model's (the
attitude loop's lag, the rotor's tilt force; measured: docs/planning.md, `helicopter-uncertainty`).
"""

from dataclasses import dataclass, field

import numpy as np
from scipy.special import ndtr

from dgmc_drake import checks
from dgmc_drake.planning.roadmap import Planner, edge_segments


@dataclass(frozen=True)
class UncertaintyModel:
    """The disturbance, tracking and estimation model (module docstring).

    Args:
        h: the step (s), the planning model's.
        force_sigma: standard deviations of the external force per unit mass, (x, y, z) m/s² (or one
            number for all three).
        kp, kd: the tracking law's position (1/s²) and velocity (1/s) gains.
        initial_sigma: (position m, velocity m/s) standard deviations of the state at the start.
    """

    h: float
    force_sigma: tuple = (0.7, 0.7, 0.35)
    kp: float = 1.0
    kd: float = 1.6
    initial_sigma: tuple = (0.1, 0.05)

    def __post_init__(self):
        checks.time_step(self.h, "h")
        sigma = np.asarray(self.force_sigma, dtype=float)
        if sigma.shape not in ((), (1,), (3,)):
            raise ValueError(f"force_sigma must be one standard deviation or three (x, y, z), got {self.force_sigma!r}")
        sigma = checks.nonnegative(self.force_sigma, "force_sigma", (3,))
        object.__setattr__(self, "force_sigma", tuple(sigma.tolist()))
        checks.positive(self.kp, "kp")
        checks.positive(self.kd, "kd")
        s0 = np.asarray(self.initial_sigma, dtype=float)
        if s0.shape != (2,) or not np.all(np.isfinite(s0)) or np.any(s0 < 0):
            raise ValueError(
                f"initial_sigma must be (position, velocity) standard deviations ≥ 0, got {self.initial_sigma!r}"
            )

    @property
    def A(self):
        h, I = self.h, np.eye(3)
        return np.block([[I, h * I], [np.zeros((3, 3)), I]])

    @property
    def B(self):
        return np.vstack([self.h**2 / 2 * np.eye(3), self.h * np.eye(3)])

    @property
    def L(self):
        return np.hstack([self.kp * np.eye(3), self.kd * np.eye(3)])

    @property
    def W(self):
        """Σ_w, the force covariance (3×3)."""
        return np.diag(np.square(self.force_sigma))

    def initial(self):
        """Σ_0 of (e, ε) before the first measurement: the estimate starts at the nominal state, so ε = e."""
        sp, sv = self.initial_sigma
        P0 = np.diag([sp**2] * 3 + [sv**2] * 3)
        return np.block([[P0, P0], [P0, P0]])


def measurement_variance(beacons, positions):
    """The variance (m², per axis) of the combined beacon position measurement at each position (N,),
    inf where no beacon is heard: 1 / Σ_i σ_i(d_i)⁻² over the beacons within range."""
    positions = np.atleast_2d(np.asarray(positions, dtype=float))
    information = np.zeros(len(positions))
    for b in beacons:
        d = np.linalg.norm(positions - b.position, axis=1)
        heard = d <= b.range
        information = information + np.where(heard, 1.0 / np.maximum(b.sigma(d), 1e-12) ** 2, 0.0)
    with np.errstate(divide="ignore"):
        return np.where(information > 0, 1.0 / information, np.inf)


def kalman_update(P, variance):
    """The filter covariance after a position measurement with per-axis ``variance`` (H = [I 0]):
    (P − K H P, K) with K = P Hᵀ (H P Hᵀ + variance·I)⁻¹ (no update for an infinite variance)."""
    if not np.isfinite(variance):
        return P, np.zeros((P.shape[0], 3))
    S = P[:3, :3] + variance * np.eye(3)
    K = np.linalg.solve(S, P[:3, :]).T
    return P - K @ P[:3, :], K


def propagate(model, beacons, positions, sigma=None):
    """The joint covariances Σ_k (K+1, 12, 12) of (e, ε) after each knot's measurement along a nominal
    path with ``positions`` (K+1, 3): from `UncertaintyModel.initial` updated with knot 0's measurement,
    or from ``sigma``, Σ at knot 0 with its measurement already taken (a roadmap node's end)."""
    positions = np.asarray(positions, dtype=float)
    A, B, L, W = model.A, model.B, model.L, model.W
    M = np.block([[A - B @ L, B @ L], [np.zeros((6, 6)), A]])
    G = np.vstack([B, B])
    Q = G @ W @ G.T
    variance = measurement_variance(beacons, positions)
    out = np.empty((len(positions), 12, 12))
    S = model.initial() if sigma is None else np.array(sigma, dtype=float)
    for k in range(len(positions)):
        if k > 0:
            S = M @ S @ M.T + Q
        if k > 0 or sigma is None:
            S = _update_joint(S, variance[k])
        out[k] = S
    return out


def _update_joint(S, variance):
    """Σ of (e, ε) after the filter's update: ε ← (I − KH) ε − K ν."""
    if not np.isfinite(variance):
        return S
    _, K = kalman_update(S[6:, 6:], variance)
    T = np.eye(12)
    T[6:, 6:] -= np.hstack([K, np.zeros((6, 3))])  # I − KH, H = [I 0]
    out = T @ S @ T.T
    out[6:, 6:] += variance * K @ K.T
    return 0.5 * (out + out.T)


def position_covariance(sigma):
    """Σ_pos of the vehicle (…, 3, 3) from joint covariances (…, 12, 12)."""
    return np.asarray(sigma)[..., :3, :3]


class RiskMap:
    """The terrain's clearance and normal on a grid, and the contact probability of a Gaussian position.

    The Euclidean distance transform of the scene's heightmap solids on a grid of ``voxel`` (m) over the
    scene's bounds gives the distance from a point to the terrain, less half a voxel, and its gradient
    the normal. It is an approximation to within about a voxel, not a bound: the surface lies anywhere
    between a free and a solid grid point, and queries between grid points are interpolated. Less the
    vehicle's bounding radius ``vehicle_radius`` (conservative for the vehicle's shape).
    """

    def __init__(self, scene, vehicle_radius, voxel=0.25):
        from scipy.ndimage import distance_transform_edt

        from dgmc_drake.geometry.meshes import heightmap_height

        terrains = [o.shape.params for o in scene.colliding if o.shape.type == "heightmap"]
        if not terrains:
            raise ValueError(f"scene {scene.name!r} has no heightmap terrain to take the collision risk from")
        if scene.lower is None or scene.planar:
            raise ValueError(f"scene {scene.name!r} must be 3-D with bounds")
        self.voxel = checks.positive(voxel, "voxel")
        self.vehicle_radius = checks.nonnegative(vehicle_radius, "vehicle_radius")
        self.lower = np.asarray(scene.lower, float) - 2 * voxel
        upper = np.asarray(scene.upper, float) + 2 * voxel
        shape = np.ceil((upper - self.lower) / voxel).astype(int) + 1
        axes = [self.lower[i] + voxel * np.arange(shape[i]) for i in range(3)]
        X, Y = np.meshgrid(axes[0], axes[1], indexing="ij")
        solid = np.zeros(tuple(shape), bool)
        for params in terrains:
            z = heightmap_height(params, X.ravel(), Y.ravel()).reshape(X.shape)
            z = np.where(np.isnan(z), -np.inf, z)
            solid |= axes[2][None, None, :] <= z[..., None]
        distance = distance_transform_edt(~solid, sampling=voxel) - voxel / 2
        self.distance = distance.astype(np.float32)
        self.gradient = np.stack(np.gradient(distance, voxel), 0).astype(np.float32)

    def query(self, positions):
        """(clearance (N,), unit normals (N, 3)) at positions (N, 3): the distance to the terrain less the
        vehicle radius, and the direction away from it."""
        from scipy.ndimage import map_coordinates

        positions = np.atleast_2d(np.asarray(positions, float))
        index = ((positions - self.lower) / self.voxel).T
        d = map_coordinates(self.distance, index, order=1, mode="nearest")
        n = np.stack([map_coordinates(g, index, order=1, mode="nearest") for g in self.gradient], -1)
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        n = np.where(norm > 1e-9, n / np.maximum(norm, 1e-12), np.array([0.0, 0.0, 1.0]))
        return d - self.vehicle_radius, n

    def knot_risk(self, positions, covariances):
        """Per knot 1 − Φ(d/σ_n), σ_n² = nᵀΣ_pos n (N,), for positions (N, 3) and Σ_pos (N, 3, 3)."""
        d, n = self.query(positions)
        s = np.sqrt(np.maximum(np.einsum("ki,kij,kj->k", n, covariances, n), 1e-18))
        return ndtr(-d / s)


def vehicle_vertices(shapes):
    """The vertices (V, 3) of the vehicle geometry (`Shape`s) in the body frame."""
    from dgmc_drake.geometry.meshes import shape_mesh

    return np.concatenate([np.asarray(shape_mesh(s).vertices, float) for s in shapes])


def vehicle_radius(shapes):
    """The radius of the ball round the body origin holding every vertex of the vehicle geometry."""
    return float(np.linalg.norm(vehicle_vertices(shapes), axis=1).max())


@dataclass
class Belief:
    """What a `RiskPlanner` node carries: Σ of (e, ε) at its end knot and the risk summed along the way."""

    sigma: np.ndarray = field(repr=False)
    risk: float = 0.0


def path_uncertainty(model, beacons, risk_map, configurations):
    """Along a path's configurations: {"sigma": Σ_k, "position_std": √λ_max(Σ_pos), "knot_risk": the
    per-knot contact probabilities, "risk_sum": the union bound, "risk_max": the largest knot's}."""
    positions = np.asarray(configurations)[:, :3, 3]
    sigma = propagate(model, beacons, positions)
    pos = position_covariance(sigma)
    risk = risk_map.knot_risk(positions, pos)
    return {
        "sigma": sigma,
        "position_std": np.sqrt(np.linalg.eigvalsh(pos)[:, -1]),
        "knot_risk": risk,
        "risk_sum": float(risk.sum()),
        "risk_max": float(risk.max()),
    }


class RiskPlanner(Planner):
    """The roadmap (`Planner`, objective "length") with cost length + ``risk_weight``·(union bound of the
    terrain contact probability), nodes carrying their covariance (module docstring).

    Args: as `Planner`, plus ``uncertainty`` (`UncertaintyModel`), ``beacons``, ``risk_map`` (`RiskMap`)
    and ``risk_weight`` (m per unit of probability, ≥ 0)."""

    def __init__(self, library, world, start, goal, *, uncertainty, beacons, risk_map, risk_weight, **options):
        self.uncertainty, self.beacons, self.risk_map = uncertainty, tuple(beacons), risk_map
        self.risk_weight = checks.nonnegative(risk_weight, "risk_weight")
        super().__init__(library, world, start, goal, objective="length", **options)
        root = self.nodes[0]
        here = self.model.position(root.pose)[None]
        sigma = propagate(uncertainty, self.beacons, here)
        risk = float(risk_map.knot_risk(here, position_covariance(sigma))[0])
        root.belief = Belief(sigma[-1], risk)
        root.cost = risk_weight * risk

    def edge_cost(self, node, sequence, cost, last_steps=None):
        model = self.model
        positions = [
            model.position(
                model.configuration(
                    model.place(
                        pose,
                        self.library.primitives[i].states
                        if steps is None
                        else self.library.primitives[i].states[: steps + 1],
                    )
                )
            )[1:]
            for pose, i, steps in edge_segments(self.library, node.pose, sequence, last_steps)
        ]
        positions = np.concatenate([model.position(node.pose)[None]] + positions)
        sigma = propagate(self.uncertainty, self.beacons, positions, sigma=node.belief.sigma)
        risk = self.risk_map.knot_risk(positions[1:], position_covariance(sigma[1:]))
        added = float(risk.sum())
        belief = Belief(sigma[-1], node.belief.risk + added)
        return cost + self.risk_weight * added, belief

    def belief_key(self, belief):
        if belief is None:  # the root, before its belief is set
            return ()
        spread = float(np.sqrt(np.linalg.eigvalsh(position_covariance(belief.sigma))[-1]))
        return (int(np.floor(2 * np.log2(max(spread, 1e-3)))),)


@dataclass
class MonteCarlo:
    """`monte_carlo`'s answer: runs, collisions, the probability with its 95 % Wilson interval, and the
    sampled position errors (runs, K+1, 3) when kept."""

    runs: int
    collisions: int
    probability: float
    interval: tuple
    errors: np.ndarray = field(default=None, repr=False)


def wilson_interval(successes, n, z=1.959964):
    """The Wilson score interval of a binomial proportion (95 % by default)."""
    if not (int(n) == n and n >= 1 and 0 <= successes <= n):
        raise ValueError(f"wilson_interval needs n ≥ 1 trials and 0 ≤ successes ≤ n, got {successes!r} of {n!r}")
    p = successes / n
    centre = (p + z**2 / (2 * n)) / (1 + z**2 / n)
    half = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / (1 + z**2 / n)
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))


DYNAMICS = ("helicopter", "translational")
"""`monte_carlo`'s truth models: the full helicopter integrator or the linearised translational model."""


def monte_carlo(
    model,
    beacons,
    configurations,
    terrain,
    vertices,
    runs,
    seed=0,
    keep_errors=False,
    batch=500,
    dynamics="translational",
    vehicle=None,
    velocities=None,
    controls=None,
    tracker=None,
):
    """Closed-loop runs of the disturbed vehicle along a nominal path (module docstring): sampled forces,
    sampled beacon measurements, each run's own Kalman filter and the tracking law; a run collides when a
    vehicle ``vertices`` (V, 3, body frame) point lies below the ``terrain`` heightmap (its params).

    ``dynamics`` picks the truth: ``"translational"`` (the linear model the covariance is propagated
    with; the vehicle at the nominal attitude) or ``"helicopter"``: the `Helicopter` ``vehicle``
    (`Helicopter.step_batch`) from the nominal ``configurations`` (K+1, 4, 4), node ``velocities``
    (K+1, 6) and ``controls`` (K, 4) of a path of its own integrator, closed round ``tracker`` (default
    `HelicopterTracker(vehicle)`) with the tracking law's acceleration as its correction; the vehicle at
    the run's own attitude. Both draw the same random numbers in the same order, so with one seed they
    see the same forces and measurement noises (common random numbers). Returns a `MonteCarlo`."""
    from dgmc_drake.geometry.meshes import heightmap_height

    runs = checks.positive_integer(runs, "runs")
    batch = checks.positive_integer(batch, "batch")
    if dynamics not in DYNAMICS:
        raise ValueError(f"dynamics must be one of {DYNAMICS}, got {dynamics!r}")
    G = np.asarray(configurations, float)
    nominal = G[:, :3, 3]
    rotations = G[:, :3, :3]
    helicopter = dynamics == "helicopter"
    if helicopter:
        if vehicle is None or velocities is None or controls is None:
            raise ValueError("dynamics='helicopter' needs the vehicle and the path's node velocities and controls")
        from dgmc_drake.vehicles.helicopter_control import HelicopterTracker

        tracker = HelicopterTracker(vehicle) if tracker is None else tracker
        nominal_nu = np.asarray(velocities, float)
        nominal_u = np.asarray(controls, float)
        if nominal_nu.shape != (len(G), 6) or nominal_u.shape != (len(G) - 1, 4):
            raise ValueError(
                f"velocities must be ({len(G)}, 6) and controls ({len(G) - 1}, 4) for {len(G)} configurations, "
                f"got {nominal_nu.shape} and {nominal_u.shape}"
            )
        nominal_v = np.einsum("kij,kj->ki", rotations, nominal_nu[:, 3:])  # world velocities
    rng = np.random.default_rng(seed)
    A, B, L = model.A, model.B, model.L
    sp, sv = model.initial_sigma
    P0 = np.diag([sp**2] * 3 + [sv**2] * 3)
    force = np.asarray(model.force_sigma)
    collided = np.zeros(runs, bool)
    kept = np.zeros((runs, len(G), 3)) if keep_errors else None
    for start in range(0, runs, batch):
        m = min(batch, runs - start)
        e = rng.standard_normal((m, 6)) * np.sqrt(np.diag(P0))
        if helicopter:  # the run's state: the nominal one displaced by e (world position and velocity)
            g = np.tile(G[0], (m, 1, 1))
            g[:, :3, 3] += e[:, :3]
            nu = np.tile(nominal_nu[0], (m, 1))
            nu[:, 3:] += e[:, 3:] @ rotations[0]  # Rᵀ δv, the body velocity's change
        estimate = np.zeros((m, 6))  # x̂ − x^nom
        P = np.tile(P0, (m, 1, 1))
        hit = np.zeros(m, bool)
        for k in range(len(G)):
            if k > 0:
                u = -estimate @ L.T
                w = rng.standard_normal((m, 3)) * force
                if helicopter:
                    commands = tracker.controls(g, nu, G[k - 1], nominal_nu[k - 1], nominal_u[k - 1], u)
                    g, nu = vehicle.step_batch(g, nu, commands, w)
                    e = np.concatenate(
                        [g[:, :3, 3] - nominal[k], np.einsum("mij,mj->mi", g[:, :3, :3], nu[:, 3:]) - nominal_v[k]], -1
                    )
                else:
                    e = e @ A.T + (u + w) @ B.T
                estimate = estimate @ A.T + u @ B.T
                P = A @ P @ A.T + B @ model.W @ B.T
            true = nominal[k] + e[:, :3]
            believed = nominal[k] + estimate[:, :3]
            information, weighted = np.zeros(m), np.zeros((m, 3))
            for b in beacons:
                d_true = np.linalg.norm(true - b.position, axis=1)
                heard = d_true <= b.range
                z = true + rng.standard_normal((m, 3)) * b.sigma(d_true)[:, None]
                weight = np.where(
                    heard, 1.0 / np.maximum(b.sigma(np.linalg.norm(believed - b.position, axis=1)), 1e-12) ** 2, 0.0
                )
                information += weight
                weighted += weight[:, None] * (z - nominal[k])
            seen = information > 0
            if seen.any():
                variance = 1.0 / information[seen]
                Ps = P[seen]
                S = Ps[:, :3, :3] + variance[:, None, None] * np.eye(3)
                K = np.linalg.solve(S, Ps[:, :3, :]).transpose(0, 2, 1)
                innovation = weighted[seen] / information[seen][:, None] - estimate[seen, :3]
                estimate[seen] += np.einsum("mij,mj->mi", K, innovation)
                P[seen] = Ps - K @ Ps[:, :3, :]
            attitude = g[:, :3, :3] if helicopter else rotations[k][None]
            world = np.einsum("mij,vj->mvi", attitude, vertices) + true[:, None, :]
            ground = heightmap_height(terrain, world[..., 0].ravel(), world[..., 1].ravel()).reshape(world.shape[:2])
            hit |= np.any(world[..., 2] < np.nan_to_num(ground, nan=-np.inf), axis=1)
            if keep_errors:
                kept[start : start + m, k] = e[:, :3]
        collided[start : start + m] = hit
    count = int(collided.sum())
    return MonteCarlo(runs, count, count / runs, wilson_interval(count, runs), kept)
