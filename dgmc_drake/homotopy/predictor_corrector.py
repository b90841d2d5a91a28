"""The predictor–corrector method (thesis Sec. 5.2.2) for a homotopy H(x, λ) = 0, H: R^{N+1} → R^N.

The solution curve c(s) = (x(s), λ(s)) is traced by arc length from (x₁, 1) towards λ = 0:

- Tangent: from the QR decomposition DHᵀ = Q [R; 0ᵀ], t is the last column of Q (DH t = 0, |t| = 1).
- Orientation: t is kept pointing the same way along the curve (t·t_previous > 0; at the start, λ
  decreasing). The sign of det [DH; tᵀ] is monitored: it changes only where DH loses rank, and
  each change is reported as a bifurcation point (the midpoint of the step that crossed it; the
  trace goes straight on through, along the branch it was on).
- Predictor: u + h t. Corrector: Newton's method with the minimum-norm step u ← u − DH⁺ H(u), which
  projects back onto the curve perpendicular to it.
- Step-size control: a corrector that converges in ≤ 2 iterations, moving the point by less than h/4,
  grows h by 1.5 (up to ``max_step``). A slow one (> 4 iterations) shrinks it by 0.7. A failed one
  halves it and retries; below ``min_step`` the trace fails.
- Turning points: λ's tangent component changing sign (located where it interpolates to zero between
  the two points). They are recorded, and the trace continues through them, which the embedding
  method cannot do.
- End: a step that would cross λ = 0 is shortened to land on it and corrected with λ held at 0, so H
  is never evaluated outside [end, start] (differences are one-sided there too).

The Jacobian is the caller's (``jacobian(x, λ)`` → N×(N+1)), or central differences when none is given.
"""

from dataclasses import dataclass, field

import numpy as np


@dataclass
class TracePoint:
    x: np.ndarray
    lam: float


@dataclass
class TraceResult:
    """x at λ = 0 (``x``), the accepted points, turning points and bifurcation points (as (x, λ)), and
    counts of steps, rejected steps and H evaluations."""

    x: np.ndarray
    path: list = field(repr=False)
    turning_points: list
    bifurcations: list
    steps: int
    rejected: int
    evaluations: int


class TraceFailure(RuntimeError):
    """The trace could not continue (step below its floor, or too many steps); ``path`` holds it so far."""

    def __init__(self, message, path):
        super().__init__(message)
        self.path = path


def tangent(DH):
    """The unit tangent of the curve, from the QR decomposition of DHᵀ: the last column of Q."""
    Q, _ = np.linalg.qr(np.asarray(DH, float).T, mode="complete")
    return Q[:, -1]


def _numeric_jacobian(H, u, bounds, step=1e-7):
    """Central differences, one-sided in λ (the last entry) at the ends of ``bounds`` so H is never
    asked for λ outside them."""
    columns = []
    for i in range(len(u)):
        e = np.zeros(len(u))
        e[i] = step * max(1.0, abs(u[i]))
        if i == len(u) - 1 and u[i] + e[i] > bounds[1]:
            columns.append((H(u) - H(u - e)) / e[i])
        elif i == len(u) - 1 and u[i] - e[i] < bounds[0]:
            columns.append((H(u + e) - H(u)) / e[i])
        else:
            columns.append((H(u + e) - H(u - e)) / (2 * e[i]))
    return np.array(columns).T


def trace(
    H, x1, jacobian=None, step=0.05, min_step=1e-8, max_step=0.5, tolerance=1e-10, max_steps=10000, start=1.0, end=0.0
):
    """Traces H(x, λ) = 0 from (x₁, start) to λ = end and returns a `TraceResult`.

    Args:
        H: (x, λ) ↦ R^N residual. jacobian: (x, λ) ↦ N×(N+1) matrix [∂H/∂x, ∂H/∂λ] (default: differences).
        x1: a point with H(x₁, start) ≈ 0 (it is corrected first).
        step, min_step, max_step: arc-length steps. tolerance: the corrector's |H|∞ target.
    """
    x1 = np.atleast_1d(np.asarray(x1, float))
    if x1.ndim != 1 or not np.all(np.isfinite(x1)):
        raise ValueError(f"x1 must be a finite vector, got {x1!r}")
    for name, value in (("step", step), ("min_step", min_step), ("max_step", max_step), ("tolerance", tolerance)):
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be positive and finite, got {value!r}")
    if not (np.isfinite(start) and np.isfinite(end) and start != end):
        raise ValueError(f"start and end must be finite and different, got {start!r} and {end!r}")
    bounds = (min(start, end), max(start, end))
    n = len(x1)
    count = [0]

    def h_of(u):
        count[0] += 1
        value = np.atleast_1d(np.asarray(H(u[:n], u[n]), float))
        if value.shape != (n,):
            raise ValueError(f"H must return {n} values (one per unknown in x), got shape {value.shape}")
        return value

    def dh_of(u):
        if jacobian is None:
            return _numeric_jacobian(h_of, u, bounds)
        return np.asarray(jacobian(u[:n], u[n]), float).reshape(n, n + 1)

    def correct(u, fixed_lambda=False, iterations=12):
        for k in range(iterations):
            r = h_of(u)
            if np.abs(r).max() <= tolerance:
                return u, k, True
            J = dh_of(u)
            if fixed_lambda:
                u = u.copy()
                u[:n] -= np.linalg.lstsq(J[:, :n], r, rcond=None)[0]
            else:
                u = u - np.linalg.lstsq(J, r, rcond=None)[0]  # minimum-norm step
            if not np.all(np.isfinite(u)):
                return u, k, False
        return u, iterations, bool(np.abs(h_of(u)).max() <= tolerance)

    u, _, ok = correct(np.concatenate([x1, [start]]), fixed_lambda=True)
    if not ok:
        raise TraceFailure(f"the start x₁ does not solve H(x, {start:g}) = 0 (|H| = {np.abs(h_of(u)).max():.3g})", [])
    direction = -1.0 if end < start else 1.0
    t = tangent(dh_of(u))
    if t[n] * direction < 0:
        t = -t
    sign = np.sign(np.linalg.det(np.vstack([dh_of(u), t])))
    path, turning, bifurcations = [TracePoint(u[:n].copy(), float(u[n]))], [], []
    steps = rejected = 0
    h = step
    while (u[n] - end) * direction < 0:
        if steps + rejected >= max_steps:
            raise TraceFailure(f"gave up after {max_steps} steps at λ = {u[n]:g}", path)
        landing = t[n] * direction > 0 and (u[n] + h * t[n] - end) * direction >= 0
        if landing:  # the step would cross λ = end: shorten it to land there, and correct with λ fixed
            h = (end - u[n]) / t[n]
        predicted = u + h * t
        if landing:
            predicted[n] = end
        v, iterations, ok = correct(predicted, fixed_lambda=landing)
        moved = np.linalg.norm(v - predicted) if ok else np.inf
        if not ok or (moved > h / 2 and not landing):
            rejected += 1
            h /= 2
            if h < min_step:
                raise TraceFailure(f"step fell below {min_step:g} at λ = {u[n]:g}", path)
            continue
        J = dh_of(v)
        t_new = tangent(J)
        if t_new @ t < 0:
            t_new = -t_new
        new_sign = np.sign(np.linalg.det(np.vstack([J, t_new])))
        if new_sign != sign and new_sign != 0:
            bifurcations.append(TracePoint((u[:n] + v[:n]) / 2, float((u[n] + v[n]) / 2)))
            sign = new_sign
        if t_new[n] * t[n] < 0:  # λ' changed sign between u and v: locate its zero linearly
            w = u + t[n] / (t[n] - t_new[n]) * (v - u)
            turning.append(TracePoint(w[:n].copy(), float(w[n])))
        steps += 1
        u, t = v, t_new
        path.append(TracePoint(u[:n].copy(), float(u[n])))
        if iterations <= 2 and moved < h / 4:
            h = min(1.5 * h, max_step)
        elif iterations > 4:
            h *= 0.7
    # the last step landed on λ = end (corrected there with λ fixed); polish the root once more
    final, _, ok = correct(u, fixed_lambda=True, iterations=30)
    if not ok:
        raise TraceFailure(f"Newton at λ = {end:g} did not converge", path)
    path[-1] = TracePoint(final[:n].copy(), float(end))
    return TraceResult(final[:n], path, turning, bifurcations, steps, rejected, count[0])
