"""Initial trajectories between two states (thesis Sec. 2.9.1): geodesic and Lie-algebra quadratic.

Both produce a discrete trajectory g_{0:N}, ξ_{0:N−1} with time step h whose first and last segments
carry the boundary velocities, ξ_0 = ξ_i and ξ_{N−1} = ξ_f, and whose reconstruction
g_{k+1} = g_k τ(h ξ_k) starts at g_i and ends at g_f. The N − 2 middle segments join
g_1 = g_i τ(h ξ_i) to g_{N−1} = g_f τ(−h ξ_f).

Exactness: the quadratic interpolant is exact for both maps (its middle velocities are τ⁻¹ of
consecutive points of a continuous curve). For the geodesic, (2.60)'s τ⁻¹(Δ)/(h(N−2)) is exact only
for τ = exp; for τ = cay we take the root of the group instead, h ξ = cay⁻¹(exp(log(Δ)/(N−2))), so
that cay(hξ)^(N−2) = Δ holds exactly too. Exact here means to rounding (the tests ask 1e-9).

With τ = cay every step must turn by less than π (cay⁻¹ grows like 1/(π − θ)): for ends a half
turn apart use N ≥ 4, so that no single middle step is itself a half turn.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from dgmc_drake import checks
from dgmc_drake.limits import MAX_SEGMENTS

if TYPE_CHECKING:
    from collections.abc import Callable

    from numpy.typing import ArrayLike

    from dgmc_drake.lie.group import LieGroup


def _states(group, g_initial, xi_initial, g_final, xi_final):
    """The two boundary states, each a single (g, ξ) of floats."""
    checked = (
        group.checked_element(g_initial, "g_initial"),
        group.checked_algebra(xi_initial, "xi_initial"),
        group.checked_element(g_final, "g_final"),
        group.checked_algebra(xi_final, "xi_final"),
    )
    for name, value, rank in zip(("g_initial", "xi_initial", "g_final", "xi_final"), checked, (2, 1, 2, 1)):
        if value.ndim != rank:
            raise ValueError(f"{name} must be a single state (no batch axes), got shape {value.shape}")
        checks.float_only(value, name, "interpolation")
    return checked


def _displacement(group, tau_map, g_from, g_to, what):
    """τ⁻¹(g_from⁻¹ g_to), with an error that says which displacement was singular."""
    try:
        return tau_map.inv(group.inverse(g_from) @ g_to)
    except ValueError as error:
        raise ValueError(f"{what} cannot be expressed with {tau_map.name}⁻¹: {error}") from None


def _arguments(group, g_initial, xi_initial, g_final, xi_final, N, h, tau):
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or not 3 <= N <= MAX_SEGMENTS:
        raise ValueError(
            f"N must be an integer >= 3 (two boundary segments and at least one between) and "
            f"<= {MAX_SEGMENTS}, got {N!r}"
        )
    return (
        *_states(group, g_initial, xi_initial, g_final, xi_final),
        int(N),
        checks.time_step(h, "h"),
        group.tau(tau),
    )


def _finite_velocities(xi, what):
    """``xi``, or a `ValueError` when the velocities overflow: the time step (or the duration) is too
    short for the displacement."""
    if not np.all(np.isfinite(xi)):
        raise ValueError(f"{what} overflow: the duration is too short for the displacement")
    return xi


def _reconstruct(g_initial, xi, h, tau_map):
    g = [g_initial]
    for step in tau_map(h * xi):
        g.append(g[-1] @ step)
    return np.array(g)


def geodesic(
    group: LieGroup,
    g_initial: ArrayLike,
    xi_initial: ArrayLike,
    g_final: ArrayLike,
    xi_final: ArrayLike,
    N: int,
    h: float,
    tau: str = "exp",
) -> tuple[np.ndarray, np.ndarray]:
    """Constant velocity between the boundary segments (Sec. 2.9.1.1).

    Returns (g, xi) with g of shape (N+1, n, n) and xi of shape (N, k).
    """
    g_i, xi_i, g_f, xi_f, N, h, tau_map = _arguments(group, g_initial, xi_initial, g_final, xi_final, N, h, tau)
    g_1 = g_i @ tau_map(h * xi_i)
    g_last = g_f @ tau_map(-h * xi_f)
    step = group.exp(
        _displacement(group, group.tau("exp"), g_1, g_last, "the displacement between the boundary segments") / (N - 2)
    )
    with np.errstate(over="ignore", invalid="ignore"):
        middle = _finite_velocities(
            _displacement(group, tau_map, group.identity(), step, "one geodesic step") / h,
            f"the geodesic's velocities (h={h:g})",
        )
    xi = np.concatenate([xi_i[None], np.repeat(middle[None], N - 2, axis=0), xi_f[None]])
    return _reconstruct(g_i, xi, h, tau_map), xi


def quadratic_curve(
    group: LieGroup,
    g_initial: ArrayLike,
    xi_initial: ArrayLike,
    g_final: ArrayLike,
    xi_final: ArrayLike,
    T: float,
    tau: str = "exp",
) -> Callable[[ArrayLike], tuple[np.ndarray, np.ndarray]]:
    """The continuous interpolant of Prop. 5: t ↦ (g(t), ξ(t)) on [0, T].

    g(t) = g_i τ(r(t)), r(t) = ξ_i t + c₁t²/2 + c₂t³/3 and ξ(t) = dτ_{−r(t)} ṙ(t). With
    R = τ⁻¹(g_i⁻¹ g_f) and W = dτ⁻¹_{−R} ξ_f the boundary conditions r(T) = R, ṙ(T) = W give
    c₁ = 6R/T² − 2W/T − 4ξ_i/T and c₂ = 3(R − ξ_i T)/T³ − 3c₁/(2T). (The thesis prints
    c₁ = 6(R − W)/T² − 4ξ_i/T, which is not dimensionally consistent; this is the solution of its
    own two conditions.) Returns a function of an array of times giving (g (…, n, n), ξ (…, k)).
    """
    tau_map = group.tau(tau)
    g_i, xi_i, g_f, xi_f = _states(group, g_initial, xi_initial, g_final, xi_final)
    T = checks.positive(T, "T")
    R = _displacement(group, tau_map, g_i, g_f, "the displacement g_initial⁻¹ g_final")
    W = tau_map.d_inv(-R) @ xi_f
    with np.errstate(over="ignore", invalid="ignore"):
        c1 = 6 * R / T**2 - 2 * W / T - 4 * xi_i / T
        c2 = 3 * (R - xi_i * T) / T**3 - 3 * c1 / (2 * T)
    _finite_velocities(np.concatenate([c1, c2]), f"the quadratic curve's coefficients (T={T:g})")

    def curve(t):
        t = np.asarray(t, dtype=float)[..., None]
        r = xi_i * t + c1 * t**2 / 2 + c2 * t**3 / 3
        r_dot = xi_i + c1 * t + c2 * t**2
        return g_i @ tau_map(r), (tau_map.d(-r) @ r_dot[..., None])[..., 0]

    return curve


def quadratic(
    group: LieGroup,
    g_initial: ArrayLike,
    xi_initial: ArrayLike,
    g_final: ArrayLike,
    xi_final: ArrayLike,
    N: int,
    h: float,
    tau: str = "exp",
    curve_map: str = "exp",
) -> tuple[np.ndarray, np.ndarray]:
    """Lie-algebra quadratic interpolation (Sec. 2.9.1.2), discretised for the map `tau`.

    The middle segments follow `quadratic_curve` (built with `curve_map`) from (g_1, ξ_i) to
    (g_{N−1}, ξ_f) over (N − 2)h, and ξ_k = τ⁻¹(g(t_k)⁻¹ g(t_{k+1}))/h. The curve defaults to the
    exponential map whatever τ is: the thesis builds it with τ itself, but a Cayley curve
    cay(α(t) R) spends almost all its turning near the start when the ends are far apart
    (|R| = 2 tan(θ/2) is large), which makes a poor initial guess; pass ``curve_map=tau`` for the
    thesis' construction. Returns (g (N+1, n, n), xi (N, k)).
    """
    g_i, xi_i, g_f, xi_f, N, h, tau_map = _arguments(group, g_initial, xi_initial, g_final, xi_final, N, h, tau)
    g_1 = g_i @ tau_map(h * xi_i)
    g_last = g_f @ tau_map(-h * xi_f)
    curve = quadratic_curve(group, g_1, xi_i, g_last, xi_f, (N - 2) * h, curve_map)
    points, _ = curve(h * np.arange(N - 1))
    points[-1] = g_last
    steps = group.inverse(points[:-1]) @ points[1:]
    middle = _displacement(group, tau_map, group.identity(), steps, "a step of the interpolating curve") / h
    xi = np.concatenate([xi_i[None], middle, xi_f[None]])
    return _reconstruct(g_i, xi, h, tau_map), xi
