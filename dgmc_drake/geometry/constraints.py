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
g·exp(δ). The value is taken at the nearest rotation R̂ (polar factor) and corrected to
first order, φ(R̂, p) + nᵀ(R − R̂)c, so value and gradient agree off the group too. A moving obstacle
adds ∂φ/∂t = −n·v_obstacle, used when the time step is a variable.

Between the knots (``between_knots=M``). The vehicle moves along g_k τ(s h ξ_k), s ∈ [0, 1], from g_k
to g_{k+1} (the reconstruction (2.9)). Each segment is sampled at s_j = j/M, j = 0..M, and every sample
keeps

    φ_i(g_k τ(s_j h ξ_k)) − β_ik ≥ d_s,   β_ik = h (r |ω_k| + |v_k| + v_i) / (2M),

which guarantees φ_i ≥ d_s on the whole segment: every point of s ↦ g_k τ(s h ξ_k) lies within 1/(2M) of
a sample, the signed distance is 1-Lipschitz in the displacement of the vehicle's points, and a body
point c (|c| ≤ r, the radius of the vehicle's geometry about its body origin) moves at most
h (r|ω| + |v|) per unit s. For τ = exp the body velocity along the segment is hξ itself; for τ = cay
(the matrix Cayley map (I − A/2)⁻¹(I + A/2), A = h ŝξ) it is (I − s²A²/4)⁻¹A, whose angular and linear
parts are no longer than hω and hv. v_i is obstacle i's fastest speed (0 for a static one). The
norms are smoothed, |x| ≈ √(|x|² + ε²) ≥ |x|, so that the bound stays differentiable at rest. A
`DiscreteUpdateProblem` has no ξ_k among its variables; its vehicle's update moves along g_k τ(s hξ_k)
with its own τ (exponential arcs for the nonholonomic vehicles, (3.39)), so hξ_k = τ⁻¹(g_k⁻¹ g_{k+1}).
"""

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

from dgmc_drake import checks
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


def blended(lam, q, p, value, gradient, d_p):
    """(ρ^λ, ∂ρ^λ/∂z): ρ^λ = λ|p − q₁| + (1 − λ)ρ (thesis Sec. 5.3.1.1) for the body origin p with ∂p/∂z = d_p (3,
    len(z)),
    from ρ = ``value`` with gradient ``gradient``."""
    offset = p - q
    distance = float(np.linalg.norm(offset))
    direction = offset / distance if distance > 0 else np.zeros(3)
    return lam * distance + (1 - lam) * value, lam * (direction @ d_p) + (1 - lam) * gradient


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
            lam, centres = self.blend
            d_p = np.zeros((3, len(z)))
            d_p[:, :m] = (self._E @ self.selection)[9:]
            for i, q in enumerate(centres):
                if not np.any(np.isnan(q)):
                    values[i], J[i] = blended(lam, q, p, values[i], J[i], d_p)
        return values, J

    def __call__(self, z):
        if z.dtype == object:
            values, J = self.evaluate(np.array([v.value() for v in z]))
            return InitializeAutoDiff(values, J @ ExtractGradient(z))
        return self.evaluate(z)[0]


SMOOTHING = 1e-2
"""ε of the smoothed norms √(|x|² + ε²) in the between-knot margin β_k (rad/s and m/s): the margin grows by at most
h ε (r + 1) / (2M), and its curvature at rest stays 1/ε, which quasi-Newton solvers can follow."""


def _speed_maps(group, planar):
    """(W, V) (3, k): the body angular velocity ω = Wξ and linear velocity v = Vξ of an algebra vector."""
    k = group.dim
    W, V = np.zeros((3, k)), np.zeros((3, k))
    for j in range(k):
        X = np.asarray(group.hat(np.eye(k)[j]), float)
        if planar:
            W[:, j] = [0.0, 0.0, X[1, 0]]
            V[:, j] = [X[0, 2], X[1, 2], 0.0]
        else:
            W[:, j] = [X[2, 1], X[0, 2], X[1, 0]]
            V[:, j] = X[:3, 3]
    return W, V


def segment_configurations(maps, g, xi, h, samples):
    """g_k τ(s_j h ξ_k) for s_j = j/M, j = 0..M, on every segment k ((N, M+1, n, n)): the path between the
    knots (the reconstruction (2.9) at fractions of the step). ``maps`` is a group's `UncheckedTau`."""
    g, xi = np.asarray(g, float), np.asarray(xi, float)
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise ValueError(f"samples must be a positive integer, got {samples!r}")
    if not (np.isfinite(h) and h > 0):
        raise ValueError(f"h must be finite and positive, got {h!r}")
    if g.ndim != 3 or g.shape[1] != g.shape[2] or xi.ndim != 2 or len(g) < len(xi) or not len(xi):
        raise ValueError(
            f"g must be (N + 1, n, n) configurations and xi (N, k) body velocities, got shapes {g.shape} and {xi.shape}"
        )
    if not (np.all(np.isfinite(g)) and np.all(np.isfinite(xi))):
        raise ValueError("g and xi must be finite")
    s = np.arange(samples + 1) / samples
    T = maps.tau(h * s[None, :, None] * xi[:, None, :])
    return g[: len(xi), None] @ T


class SegmentClearanceEvaluator:
    """z ↦ (φ_i(g_k τ(s_j h ξ_k)) − β_ik) for the samples s_j of segment k and every colliding obstacle i
    (rows sample-major), with z = (free entries of g_k (absent for the fixed start), ξ_k, h when it is a
    variable); see the module docstring for β_ik and the guarantee."""

    def __init__(
        self,
        world,
        maps,
        group,
        segment,
        samples,
        influence_distance,
        *,
        start=None,
        selection=None,
        constant=None,
        h=None,
        first_sample=0,
    ):
        self.world, self.maps, self.hat = world, maps, group.unchecked.hat
        self.segment, self.samples, self.influence = int(segment), int(samples), float(influence_distance)
        self.start = None if start is None else np.asarray(start, float)
        self.selection = None if selection is None else np.asarray(selection, float)
        self.constant = None if constant is None else np.asarray(constant, float)
        self.n, self.k = group.n, group.dim
        self.h = None if h is None else float(h)  # None: h is z's last entry
        self.s = np.arange(first_sample, self.samples + 1) / self.samples
        planar = world.scene.planar
        self._E = _affine_jacobian(self.n, planar, world.scene.plane_height)
        self.W, self.V = _speed_maps(group, planar)
        self.radius = world.vehicle_radius
        self.obstacle_speeds = world.obstacle_speeds
        self.count = len(world.obstacles)
        self.size = self.count * len(self.s)
        self.blend = None
        self._near = False  # whether the last evaluation found an obstacle within reach: then skip the broadphase

    def _unpack(self, z):
        m = 0 if self.start is not None else self.selection.shape[1]
        if self.start is not None:
            g = self.start
        else:
            g = (self.selection @ z[:m] + self.constant).reshape(self.n, self.n)
        xi = z[m : m + self.k]
        h = self.h if self.h is not None else z[m + self.k]
        return g, xi, h, m

    def margin(self, xi, h):
        """(β_i (count,), ∂β_i/∂ξ (k,), the same for every i, ∂β_i/∂h (count,)): the distance the vehicle may
        lose to obstacle i between a sample and the next half-way point."""
        w, v = self.W @ xi, self.V @ xi
        nw, nv = np.sqrt(w @ w + SMOOTHING**2), np.sqrt(v @ v + SMOOTHING**2)
        speed = self.radius * nw + nv + self.obstacle_speeds
        scale = 1.0 / (2 * self.samples)
        d_speed = self.radius * (self.W.T @ w) / nw + (self.V.T @ v) / nv
        return h * speed * scale, h * scale * d_speed, speed * scale

    def evaluate(self, z):
        """(values (size,), Jacobian (size, len(z)))."""
        z = np.asarray(z, float)
        g, xi, h, m = self._unpack(z)
        n, k, s = self.n, self.k, self.s
        J_count = len(s)
        T = self.maps.tau(h * s[:, None] * xi[None, :])
        D = self.maps.d(h * s[:, None] * xi[None, :])
        G = g @ T
        # ∂(g T_j)/∂ξ_l = s_j h g (dτ e_l)^ T_j and ∂/∂h = s_j g (dτ ξ)^ T_j (right-trivialised dτ).
        d_xi = (s[:, None, None, None] * h) * (g @ self.hat(np.swapaxes(D, -1, -2)) @ T[:, None])
        d_h = s[:, None, None] * (g @ self.hat(np.einsum("sab,b->sa", D, xi)) @ T)
        beta, d_beta_xi, d_beta_h = self.margin(xi, h)
        planar, height = self.world.scene.planar, self.world.scene.plane_height
        limit = self.influence + beta
        values = np.full(self.size, self.influence)
        J = np.zeros((self.size, len(z)))
        clipped = np.zeros((self.count, len(z)))
        clipped[:, m : m + k] = d_beta_xi
        if self.h is None:
            clipped[:, m + k] = d_beta_h
        if (
            self.blend is None
            and not self._near
            and self._all_far(
                G[0], (self.segment + s[0]) * h, float(np.max(limit + 2 * self.samples * beta, initial=0.0))
            )
        ):
            return values, J  # every sample beyond d_I + β_i: the constant rows d_I
        near = False
        for j in range(J_count):
            t = (self.segment + s[j]) * h
            R_affine, p = embed_affine(G[j], planar, height)
            R = polar(R_affine)
            # columns of ∂ vec(G_j)/∂z
            columns = np.zeros((n * n, len(z)))
            if self.start is None:
                columns[:, :m] = np.kron(np.eye(n), T[j].T) @ self.selection
            columns[:, m : m + k] = d_xi[j].reshape(k, n * n).T
            if self.h is None:
                columns[:, m + k] = d_h[j].ravel()
            for i, found in enumerate(self.world.proximities(R, p, t, limit.max(initial=self.influence))):
                value, gradient = limit[i], clipped[i]  # beyond the influence distance (plus β_i): d_I + β_i
                if found is not None:
                    near = True
                    normal, c = found.normal, found.body_point
                    raw = found.distance + normal @ (R_affine - R) @ c
                    if raw < limit[i]:
                        value = raw
                        gradient = np.concatenate([np.outer(normal, c).ravel(), normal]) @ self._E @ columns
                        if self.h is None and self.world.obstacles[i].moving:
                            gradient[m + k] -= (self.segment + s[j]) * (normal @ self.world.obstacles[i].velocity(t))
                if self.blend is not None and not np.any(np.isnan(self.blend[1][i])):
                    value, gradient = blended(
                        self.blend[0], self.blend[1][i], p, value, gradient, (self._E @ columns)[9:]
                    )
                elif found is None or value >= limit[i]:
                    continue  # the constant d_I row, zero gradient
                row = j * self.count + i
                values[row] = value - beta[i]
                J[row] = gradient
                J[row, m : m + k] -= d_beta_xi
                if self.h is None:
                    J[row, m + k] -= d_beta_h[i]
        self._near = near  # the next evaluation (a nearby point) is likely near too: its broadphase would be wasted
        return values, J

    def _all_far(self, g, t, reach):
        """True when no obstacle lies within ``reach`` of the vehicle at the segment's first sample: then none
        comes within d_I + β_i of any sample, which lie within the segment's travel h(r|ω| + |v| + v_i) = 2Mβ_i
        of it (one query instead of M + 1 for a segment far from everything)."""
        R_affine, p = embed_affine(g, self.world.scene.planar, self.world.scene.plane_height)
        R = polar(R_affine)
        # off the group every sample's value carries the same first-order term nᵀ(R_affine − R)c (g_k T_j with T_j's
        # rotation orthogonal): at most ‖R_affine − R‖₂ r
        reach += np.linalg.norm(R_affine - R, 2) * self.radius
        return all(found is None for found in self.world.proximities(R, p, t, reach))

    def __call__(self, z):
        if z.dtype == object:
            values, J = self.evaluate(np.array([v.value() for v in z]))
            return InitializeAutoDiff(values, J @ ExtractGradient(z))
        return self.evaluate(z)[0]


class StepSegmentClearanceEvaluator(SegmentClearanceEvaluator):
    """The `SegmentClearanceEvaluator` of segment k of a `DiscreteUpdateProblem`, whose step is no variable:
    z = (entries of g_k (absent for the fixed start), entries of g_{k+1}) and hξ_k = τ⁻¹(g_k⁻¹ g_{k+1}) with the
    vehicle's own map τ (its update moves along g_k τ(s hξ_k)), differentiated through AutoDiffXd."""

    def __init__(self, world, group, map_name, segment, samples, influence_distance, h, *, start=None, first_sample=0):
        n = group.n
        fixed = start is not None
        super().__init__(
            world,
            group.unchecked.tau(map_name),
            group,
            segment,
            samples,
            influence_distance,
            start=start,
            selection=None if fixed else np.eye(n * n),
            constant=None if fixed else np.zeros(n * n),
            h=h,
            first_sample=first_sample,
        )
        self._inverse = group.unchecked.inverse

    def _twist(self, z):
        """(hξ_k, ∂hξ_k/∂z)."""
        n, count = self.n, self.n * self.n
        Z = InitializeAutoDiff(np.asarray(z, float)).ravel()
        g = self.start if self.start is not None else Z[:count].reshape(n, n)
        zeta = self.maps.inv(self._inverse(g) @ Z[-count:].reshape(n, n))
        return ExtractValue(zeta).ravel(), ExtractGradient(zeta)

    def evaluate(self, z):
        """(values (size,), Jacobian (size, len(z))): the rows of `SegmentClearanceEvaluator` at (g_k, ξ_k = hξ_k/h),
        chained through ∂hξ_k/∂z."""
        z = np.asarray(z, float)
        zeta, d_zeta = self._twist(z)
        head = z[: len(z) - self.n * self.n]
        m = len(head)
        values, inner = super().evaluate(np.concatenate([head, zeta / self.h]))
        J = inner[:, m : m + self.k] @ d_zeta / self.h
        J[:, :m] += inner[:, :m]
        return values, J


class ClearanceConstraints:
    """The clearance constraints added to one program: ``bindings`` and ``evaluators`` (one per knot, or
    one per segment when ``between_knots`` = M samples them), ``knots`` and ``segments`` their indices, the
    safety and influence distances."""

    def __init__(self, world, safety_distance, influence_distance, between_knots=None):
        self.world = world
        self.safety_distance = safety_distance
        self.influence_distance = influence_distance
        self.between_knots = between_knots
        self.bindings, self.evaluators, self.knots, self.segments = [], [], [], []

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
            raise ValueError(
                f"the new world has {len(world.obstacles)} colliding obstacles, "
                f"the constraints {len(self.world.obstacles)}"
            )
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

    def add(self, prog, evaluator, variables, knot=None, segment=None):
        binding = prog.AddConstraint(
            evaluator, np.full(evaluator.size, self.safety_distance), np.full(evaluator.size, np.inf), variables
        )
        binding.evaluator().set_description(
            f"clearance knot {knot}" if segment is None else f"clearance segment {segment}"
        )
        self.bindings.append(binding)
        self.evaluators.append(evaluator)
        (self.knots if segment is None else self.segments).append(knot if segment is None else segment)


def _distances(safety_distance, influence_distance):
    """(d_s, d_I) checked: d_s finite and ≥ 0, d_I finite and > d_s (default d_s + max(d_s, 1 m))."""
    d_s = checks.nonnegative(safety_distance, "safety_distance")
    try:
        d_i = d_s + max(d_s, 1.0) if influence_distance is None else float(influence_distance)
    except (TypeError, ValueError):
        raise ValueError(f"influence_distance must be a number, got {influence_distance!r}") from None
    if not (np.isfinite(d_i) and d_i > d_s):
        raise ValueError(
            f"influence_distance must be finite and larger than safety_distance {d_s:g}, got {influence_distance!r}"
        )
    return d_s, d_i


BETWEEN_KNOTS = 4
"""Samples per segment of the clearance guarantee along the path that the scene programs use by default
(``between_knots`` of `add_clearance_constraints`)."""


def add_clearance_constraints(
    problem, world, safety_distance, influence_distance=None, knots=None, *, between_knots=None
):
    """Adds φ_i(g_k) ≥ d_s at the knots of a `DmocProblem` (its configuration variables g_1..g_N) or a
    `DiscreteUpdateProblem` (the configuration entries of its states x_1..x_N); with ``between_knots``,
    φ_i ≥ d_s along the whole path (module docstring): g_k τ(s h ξ_k) of a `DmocProblem`, and of a
    `DiscreteUpdateProblem` with hξ_k = τ⁻¹(g_k⁻¹ g_{k+1}) and the vehicle's own τ (``vehicle.map``).

    Args:
        problem: the program's owner; its ``prog`` receives one constraint per knot (or per segment).
        world: a `SceneWorld` of the scene (its planar flag must match the vehicle's group).
        safety_distance: d_s, m (≥ 0).
        influence_distance: d_I ≥ d_s (default d_s + max(d_s, 1 m)).
        knots: which knots 1..N to constrain (default all; the start is fixed and not constrained).
        between_knots: M ≥ 1 samples per segment: the guarantee between the knots, in place of the knot
            constraints (the start's own clearance is taken as given: when it is below d_s the first
            segment's first sample is left out). None: at the knots only.
    Returns: a `ClearanceConstraints`.
    """
    d_s, d_i = _distances(safety_distance, influence_distance)
    if between_knots is not None:
        if knots is not None:
            raise ValueError("between_knots constrains every segment; it does not take knots")
        return _add_segment_constraints(problem, world, d_s, d_i, between_knots)
    _check_group(problem, world)
    n = problem.group.n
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
        raise TypeError(
            f"add_clearance_constraints takes a DmocProblem or a DiscreteUpdateProblem, got {type(problem).__name__}"
        )
    return constraints


def _check_group(problem, world):
    """Refuses a vehicle whose group does not match the scene (3×3 planar, 4×4 3-D configurations)."""
    n = problem.group.n
    expected = 3 if world.scene.planar else 4
    if n != expected:
        raise ValueError(
            f"scene {world.scene.name!r} is {'planar' if world.scene.planar else '3-D'} (needs {expected}×{expected} "
            f"configurations); the vehicle's group {problem.group.name} has {n}×{n}"
        )


def _add_segment_constraints(problem, world, d_s, d_i, samples):
    """The between-knots constraints of a `DmocProblem`: one per segment, M + 1 samples each."""
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or not 1 <= samples <= 1000:
        raise ValueError(f"between_knots must be an integer number of samples per segment in 1..1000, got {samples!r}")
    if not hasattr(problem, "g_variables"):
        if hasattr(problem, "states"):
            return _add_step_segment_constraints(problem, world, d_s, d_i, int(samples))
        raise TypeError(f"between_knots takes a DmocProblem or a DiscreteUpdateProblem, got {type(problem).__name__}")
    if problem.galerkin:
        raise ValueError(
            "between_knots covers the midpoint and nodal rules, whose segments are g_k τ(s h ξ_k); "
            "the Galerkin rule's path runs through its internal nodes"
        )
    _check_group(problem, world)
    group, n = problem.group, problem.group.n
    mask = problem.mask.ravel()
    selection = np.eye(n * n)[:, mask]
    constant = np.where(mask, 0.0, np.eye(n).ravel())
    constraints = ClearanceConstraints(world, d_s, d_i, between_knots=int(samples))
    free_time = problem.free_time
    h = None if free_time else problem.h
    start = problem.start[0]
    first = 0 if world.clearance(start) >= d_s else 1
    for k in range(problem.N):
        tail = [problem.h] if free_time else []
        if k == 0:
            evaluator = SegmentClearanceEvaluator(
                world, problem.maps, group, 0, samples, d_i, start=start, h=h, first_sample=first
            )
            variables = np.concatenate([problem.xi[0], tail])
        else:
            evaluator = SegmentClearanceEvaluator(
                world, problem.maps, group, k, samples, d_i, selection=selection, constant=constant, h=h
            )
            variables = np.concatenate([problem.g_variables[k - 1], problem.xi[k], tail])
        constraints.add(problem.prog, evaluator, variables, segment=k)
    return constraints


def _add_step_segment_constraints(problem, world, d_s, d_i, samples):
    """The between-knots constraints of a `DiscreteUpdateProblem`: one per step, on g_k τ(s hξ_k) with the
    vehicle's own map and hξ_k = τ⁻¹(g_k⁻¹ g_{k+1}) from consecutive states."""
    _check_group(problem, world)
    group, n = problem.group, problem.group.n
    constraints = ClearanceConstraints(world, d_s, d_i, between_knots=samples)
    start = problem.start[: n * n].reshape(n, n)
    first = 0 if world.clearance(start) >= d_s else 1
    map_name = problem.vehicle.map
    try:  # hξ_k is differentiated through AutoDiffXd: the group's τ⁻¹ must take it
        group.unchecked.tau(map_name).inv(InitializeAutoDiff(np.eye(n).ravel()).reshape(n, n))
    except TypeError:
        raise TypeError(
            f"between_knots on a DiscreteUpdateProblem differentiates {group.name}'s {map_name}⁻¹ through "
            "AutoDiffXd, which it does not support; pose the problem as a DmocProblem"
        ) from None
    for k in range(problem.N):
        following = problem.states[k][: n * n]
        if k == 0:
            evaluator = StepSegmentClearanceEvaluator(
                world, group, map_name, 0, samples, d_i, problem.h, start=start, first_sample=first
            )
            variables = following
        else:
            evaluator = StepSegmentClearanceEvaluator(world, group, map_name, k, samples, d_i, problem.h)
            variables = np.concatenate([problem.states[k - 1][: n * n], following])
        constraints.add(problem.prog, evaluator, variables, segment=k)
    return constraints
