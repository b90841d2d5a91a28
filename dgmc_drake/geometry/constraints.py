"""Obstacle-avoidance constraints for DMOC programs (thesis Sec. 2.10.2): at every knot k,

    φ_i(g_k, t_k) ≥ d_s   for every colliding obstacle i,

φ_i the signed distance between the vehicle's geometry at g_k and obstacle i (the minimum over its
convex pieces), queried from `SceneGraph` through a `SceneWorld`, and clipped at the influence
distance d_I ≥ d_s: an obstacle farther than d_I contributes the constant d_I (inactive, zero gradient),
so SceneGraph's broad phase never hands far pieces to GJK. One row per obstacle keeps the constraint's
size fixed while the set of nearby pieces changes.

Gradient. The program's configuration variables are the entries of g_k (lifted, not yet exactly on the
group during the iterations), so φ is extended off the group as the distance of the vehicle moved by
the affine map x ↦ R x + p built linearly from those entries. With witness point c on the vehicle (body
frame) and unit normal n (world frame, the direction that increases the distance),

    ∂φ/∂p = n,   ∂φ/∂R = n cᵀ,

the envelope theorem for the closest-point problem; on the group this is ∂φ/∂δ = nᵀR[−ĉ, I] for
g·exp(δ) (DESIGN.md). The value is taken at the nearest rotation R̂ (polar factor) and corrected to
first order, φ(R̂, p) + nᵀ(R − R̂)c, so value and gradient agree off the group too. A moving obstacle
adds ∂φ/∂t = −n·v_obstacle, used when the time step is a variable.
"""

import numpy as np
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from dgmc_drake.geometry.world import embed_affine, polar


def _affine_jacobian(n, planar, plane_height):
    """E (12, n²): d(vec R row-major, p)/d(vec g row-major) of `embed_affine` (it is linear)."""
    def flat(g):
        R, p = embed_affine(g, planar, plane_height)
        return np.concatenate([np.asarray(R, float).ravel(), np.asarray(p, float)])

    zero = flat(np.zeros((n, n)))
    E = np.zeros((12, n * n))
    for j in range(n * n):
        probe = np.zeros(n * n)
        probe[j] = 1.0
        E[:, j] = flat(probe.reshape(n, n)) - zero
    return E


class ClearanceEvaluator:
    """z ↦ (φ_i) for the configuration g(z) = reshape(S z[:m] + g₀) at time t(z) = t₀ + k·z[m] (when
    ``time_index`` k is given, z's last entry is the time step h) or t₀."""

    def __init__(self, world, selection, constant, influence_distance, time=0.0, time_index=None):
        self.world = world
        self.selection = np.asarray(selection, float)
        self.constant = np.asarray(constant, float)
        self.n = int(round(np.sqrt(len(self.constant))))
        self.influence = float(influence_distance)
        self.time, self.time_index = float(time), time_index
        self._E = _affine_jacobian(self.n, world.scene.planar, world.scene.plane_height)
        self.size = len(world.obstacles)
        self.blend = None  # (λ, centres (M, 3) with NaN rows for obstacles left alone): see `blended`

    def configuration(self, z):
        m = self.selection.shape[1]
        return (self.selection @ np.asarray(z[:m], float) + self.constant).reshape(self.n, self.n)

    def evaluate(self, z):
        """(values (M,), Jacobian (M, len(z)))."""
        z = np.asarray(z, float)
        m = self.selection.shape[1]
        t = self.time if self.time_index is None else self.time + self.time_index * z[m]
        g = self.configuration(z)
        R_affine, p = embed_affine(g, self.world.scene.planar, self.world.scene.plane_height)
        R = polar(R_affine)
        values = np.full(self.size, self.influence)
        J = np.zeros((self.size, len(z)))
        for i, found in enumerate(self.world.proximities(R, p, t, self.influence)):
            if found is None:
                continue
            n, c = found.normal, found.body_point
            value = found.distance + n @ (R_affine - R) @ c
            if value >= self.influence:
                continue
            values[i] = value
            J[i, :m] = np.concatenate([np.outer(n, c).ravel(), n]) @ self._E @ self.selection
            if self.time_index is not None:
                obstacle = self.world.obstacles[i]
                J[i, m] = -self.time_index * (n @ obstacle.velocity(t))
        if self.blend is not None:
            values, J = self._blended(values, J, p, m)
        return values, J

    def _blended(self, values, J, p, m):
        """ρ^λ = λ|p − q₁| + (1 − λ)ρ (thesis Sec. 5.3.1.1) for the obstacles with a centre q₁."""
        lam, centres = self.blend
        for i, q in enumerate(centres):
            if np.any(np.isnan(q)):
                continue
            offset = p - q
            distance = float(np.linalg.norm(offset))
            direction = offset / distance if distance > 0 else np.zeros(3)
            gradient = np.concatenate([np.zeros(9), direction]) @ self._E @ self.selection
            values[i] = lam * distance + (1 - lam) * values[i]
            J[i, :m] = lam * gradient + (1 - lam) * J[i, :m]
            if self.time_index is not None:
                J[i, m] *= 1 - lam
        return values, J

    def __call__(self, z):
        if z.dtype == object:
            values, J = self.evaluate(np.array([v.value() for v in z]))
            return InitializeAutoDiff(values, J @ ExtractGradient(z))
        return self.evaluate(z)[0]


class ClearanceConstraints:
    """The clearance constraints added to one program: ``bindings`` and ``evaluators`` (one per knot,
    ``knots`` their indices), the safety and influence distances."""

    def __init__(self, world, safety_distance, influence_distance):
        self.world = world
        self.safety_distance = safety_distance
        self.influence_distance = influence_distance
        self.bindings, self.evaluators, self.knots = [], [], []

    def set_safety_distance(self, safety_distance, influence_distance=None):
        """New d_s (and d_I, default d_s + max(d_s, 1 m)) for every knot's constraint, in place: the
        program re-solves without a rebuild."""
        d_s, d_i = _distances(safety_distance, influence_distance)
        self.safety_distance, self.influence_distance = d_s, d_i
        for binding, evaluator in zip(self.bindings, self.evaluators):
            evaluator.influence = d_i
            binding.evaluator().UpdateLowerBound(np.full(evaluator.size, d_s))

    def set_world(self, world):
        """Points every knot's constraint at another `SceneWorld` of the same obstacles (e.g. a deformed
        scene, `dgmc_drake.homotopy.shrunk`)."""
        if len(world.obstacles) != len(self.world.obstacles):
            raise ValueError(f"the new world has {len(world.obstacles)} colliding obstacles, the constraints {len(self.world.obstacles)}")
        self.world = world
        for evaluator in self.evaluators:
            evaluator.world = world

    def set_blend(self, lam, centres):
        """Deforms the constraints to ρ^λ = λ|p − q₁| + (1 − λ)ρ (thesis Sec. 5.3.1.1) for the obstacles
        named in ``centres`` ({name: q₁ (3,)}; p is the body frame's origin); λ = 0 (or ``centres`` empty)
        is the original constraint."""
        lam = float(lam)
        if not 0 <= lam <= 1:
            raise ValueError(f"lambda must lie in [0, 1], got {lam!r}")
        table = np.full((len(self.world.obstacles), 3), np.nan)
        names = self.world.names
        for name, q in centres.items():
            if name not in names:
                raise ValueError(f"no colliding obstacle named {name!r}; there are {names}")
            table[names.index(name)] = np.asarray(q, float).reshape(3)
        blend = None if lam == 0 or not centres else (lam, table)
        for evaluator in self.evaluators:
            evaluator.blend = blend

    def add(self, prog, evaluator, variables, knot):
        binding = prog.AddConstraint(evaluator, np.full(evaluator.size, self.safety_distance),
                                     np.full(evaluator.size, np.inf), variables)
        binding.evaluator().set_description(f"clearance knot {knot}")
        self.bindings.append(binding)
        self.evaluators.append(evaluator)
        self.knots.append(knot)


def _distances(safety_distance, influence_distance):
    """(d_s, d_I) checked: d_s finite and ≥ 0, d_I finite and > d_s (default d_s + max(d_s, 1 m))."""
    try:
        d_s = float(safety_distance)
    except (TypeError, ValueError):
        raise ValueError(f"safety_distance must be a number, got {safety_distance!r}") from None
    if not (np.isfinite(d_s) and d_s >= 0):
        raise ValueError(f"safety_distance must be finite and non-negative, got {safety_distance!r}")
    try:
        d_i = d_s + max(d_s, 1.0) if influence_distance is None else float(influence_distance)
    except (TypeError, ValueError):
        raise ValueError(f"influence_distance must be a number, got {influence_distance!r}") from None
    if not (np.isfinite(d_i) and d_i > d_s):
        raise ValueError(f"influence_distance must be finite and larger than safety_distance {d_s:g}, got {influence_distance!r}")
    return d_s, d_i


def add_clearance_constraints(problem, world, safety_distance, influence_distance=None, knots=None):
    """Adds φ_i(g_k) ≥ d_s at the knots of a `DmocProblem` (its configuration variables g_1..g_N) or a
    `DiscreteUpdateProblem` (the configuration entries of its states x_1..x_N).

    Args:
        problem: the program's owner; its ``prog`` receives one constraint per knot.
        world: a `SceneWorld` of the scene (its planar flag must match the vehicle's group).
        safety_distance: d_s, m (≥ 0).
        influence_distance: d_I ≥ d_s (default d_s + max(d_s, 1 m)).
        knots: which knots 1..N to constrain (default all; the start is fixed and not constrained).
    Returns: a `ClearanceConstraints`.
    """
    d_s, d_i = _distances(safety_distance, influence_distance)
    n = problem.group.n
    expected = 3 if world.scene.planar else 4
    if n != expected:
        raise ValueError(f"scene {world.scene.name!r} is {'planar' if world.scene.planar else '3-D'} (needs {expected}×{expected} "
                         f"configurations); the vehicle's group {problem.group.name} has {n}×{n}")
    N = problem.N
    knots = list(range(1, N + 1)) if knots is None else [int(k) for k in knots]
    for k in knots:
        if not 1 <= k <= N:
            raise ValueError(f"knots must lie in 1..N = 1..{N}, got {k}")
    moving = any(o.moving for o in world.obstacles)
    constraints = ClearanceConstraints(world, d_s, d_i)
    if hasattr(problem, "g_variables"):  # DmocProblem: masked entries of g_k
        mask = problem.mask.ravel()
        selection = np.eye(n * n)[:, mask]
        constant = np.where(mask, 0.0, np.eye(n).ravel())
        free_time = problem.free_time
        for k in knots:
            variables = problem.g_variables[k - 1]
            if free_time and moving:
                evaluator = ClearanceEvaluator(world, selection, constant, d_i, 0.0, time_index=k)
                variables = np.concatenate([variables, [problem.h]])
            else:
                evaluator = ClearanceEvaluator(world, selection, constant, d_i, 0.0 if free_time else k * problem.h)
            constraints.add(problem.prog, evaluator, variables, k)
    elif hasattr(problem, "states"):  # DiscreteUpdateProblem: x_k starts with g_k row-major
        for k in knots:
            evaluator = ClearanceEvaluator(world, np.eye(n * n), np.zeros(n * n), d_i, k * problem.h)
            constraints.add(problem.prog, evaluator, problem.states[k - 1][: n * n], k)
    else:
        raise TypeError(f"add_clearance_constraints takes a DmocProblem or a DiscreteUpdateProblem, got {type(problem).__name__}")
    return constraints
