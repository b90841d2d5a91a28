"""Feedback on the group: LQR about an equilibrium or a trim, and TVLQR along a trajectory of the vehicle's
own discrete dynamics, as Drake `LeafSystem`s.

Both work in the local coordinates δ of the vehicles' `retract`/`local` (δ_g ∈ 𝔤 for the configuration,
then the velocity or shape coordinates), where the vehicle's step linearises exactly to δ⁺ = A δ + B δu
(`linearize`). A vehicle's raw state (the entries of g, then ξ) has directions that are not directions of
the group; Riccati equations on it are not stabilisable, and Drake's own check aborts. In δ they are.

- `TangentLqr(vehicle, state, control, Q, R)`: u = ū − K·local(x, x̄_k), K from Drake's
  `DiscreteTimeLinearQuadraticRegulator` on (A, B) at (x̄, ū). The reference x̄_k is x̄ advanced k steps by
  the vehicle's own step under ū: x̄ itself at an equilibrium (hover, rest), the steady motion at a trim.
  The gain is exact for an equilibrium, and for a trim when the vehicle's dynamics are invariant under
  the trim's motion (the helicopter's: yaw and translation), which `invariance_error` measures.
- `Tvlqr(vehicle, start, controls, Q, R, Qf)`: the nominal x̄_0..x̄_N is the vehicle's own `simulate` from
  ``start`` under ``controls``; u_k = ū_k − K_k·local(x, x̄_k) with the discrete Riccati recursion
      S_N = Q_f,  K_k = (R + B_kᵀS_{k+1}B_k)⁻¹ B_kᵀS_{k+1}A_k,  S_k = Q + A_kᵀS_{k+1}(A_k − B_k K_k)
  on (A_k, B_k) = linearize(x̄_k, ū_k): the discrete-mechanics analogue of Drake's
  `FiniteHorizonLinearQuadraticRegulator`. Past t_N it holds K_{N−1} about x̄_N with ū_{N−1}.

Ports: ``state`` (input, the vehicle's state vector) and ``control`` (output). Connect the vehicle's
``state`` output to the first and the second to the vehicle's ``control`` input: the vehicles have no
feedthrough, so the loop is not algebraic. The control at time t uses step k = ⌊(t − t₀)/h⌋, the step the
vehicle's periodic update at t takes.
"""

import numpy as np
from pydrake.systems.controllers import DiscreteTimeLinearQuadraticRegulator
from pydrake.systems.framework import LeafSystem

from dgmc_drake import checks
from dgmc_drake.control.disturbances import step_index
from dgmc_drake.optimization.transcription import bounds_pair


def _bounds(bounds, m):
    """(lower, upper) as m-vectors with lower ≤ upper (`bounds_pair`), or None."""
    return None if bounds is None else bounds_pair(bounds, m, "control_bounds", np.inf)


def _clip(u, bounds):
    return u if bounds is None else np.clip(u, *bounds)


def _weights(matrix, size, name, definite):
    """A symmetric size × size weight (a scalar or a vector is its diagonal), positive semidefinite (or
    ``definite``): clear errors, not Drake's abort."""
    W = np.asarray(matrix, dtype=float)
    if W.ndim == 0:
        W = W * np.eye(size)
    elif W.ndim == 1:
        if W.shape != (size,):
            raise ValueError(f"{name} must be a {size}-vector diagonal or a {size}×{size} matrix, got shape {W.shape}")
        W = np.diag(W)
    if W.shape != (size, size):
        raise ValueError(f"{name} must be {size}×{size} (the vehicle's local coordinates), got shape {W.shape}")
    if not np.all(np.isfinite(W)):
        raise ValueError(f"{name} must be finite")
    if np.abs(W - W.T).max() > 1e-9 * max(1.0, np.abs(W).max()):
        raise ValueError(f"{name} must be symmetric")
    lowest = float(np.linalg.eigvalsh(W).min())
    if lowest < (1e-12 if definite else -1e-12) * max(1.0, np.abs(W).max()):
        raise ValueError(
            f"{name} must be positive {'definite' if definite else 'semidefinite'}, "
            f"its smallest eigenvalue is {lowest:.3g}"
        )
    return (W + W.T) / 2


def check_stabilizable(A, B, Q, tolerance=1e-9):
    """Raises ValueError unless (A, B) is stabilisable and (A, Q) detectable (the Hautus tests on every
    eigenvalue |λ| ≥ 1): the conditions under which the discrete Riccati equation has its stabilising
    solution, checked here because Drake's own check aborts the process."""
    n = len(A)
    scale = max(1.0, np.abs(A).max(), np.abs(B).max())
    values, vectors = np.linalg.eig(A)
    for value, vector in zip(values, vectors.T):
        if abs(value) < 1 - tolerance:
            continue
        if np.linalg.matrix_rank(np.hstack([A - value * np.eye(n), B]), tol=1e-8 * scale) < n:
            raise ValueError(
                f"(A, B) is not stabilisable: the mode λ = {value:.6g} (|λ| = {abs(value):.6g}) cannot be moved "
                "by the controls"
            )
        if np.linalg.norm(Q @ vector) <= 1e-10 * max(1.0, np.abs(Q).max()):
            raise ValueError(
                f"(A, Q) is not detectable: Q does not weigh the mode λ = {value:.6g} (|λ| = {abs(value):.6g})"
            )


def riccati_recursion(linearizations, Q, R, Qf):
    """(gains K_0..K_{N−1}, S_0..S_N): the discrete Riccati recursion S_N = Q_f, K_k = (R + B_kᵀS_{k+1}B_k)⁻¹
    B_kᵀS_{k+1}A_k, S_k = Q + A_kᵀS_{k+1}(A_k − B_k K_k) on [(A_k, B_k)]."""
    S = Qf
    gains, costs = [], [S]
    for A, B in reversed(linearizations):
        K = np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
        S = Q + A.T @ S @ (A - B @ K)
        S = (S + S.T) / 2
        gains.append(K)
        costs.append(S)
    return np.array(gains[::-1]), np.array(costs[::-1])


class TangentLqr(LeafSystem):
    """u = ū − K·local(x, x̄_k), the discrete LQR of the vehicle's tangent linearisation at (x̄, ū) (module
    docstring).

    Args:
        vehicle: the (float) vehicle; its `linearize`, `step` and `local`.
        state: the reference state x̄ at ``start_time`` (an equilibrium, or a trim's state).
        control: the reference control ū (the equilibrium's or the trim's).
        Q, R: weights on δ (tangent_size) and on δu (the controls): matrices, or vectors / scalars for
            diagonals; Q ⪰ 0, R ≻ 0.
        start_time: when the reference is at x̄ (default 0).
        control_bounds: (lower, upper) the output is clipped to (default none).

    Attributes: ``K`` (m × tangent_size), ``S`` (the Riccati solution), ``A``, ``B``.
    """

    def __init__(self, vehicle, state, control, Q, R, start_time=0.0, control_bounds=None):
        LeafSystem.__init__(self)
        self.vehicle = vehicle
        self.reference_state = vehicle.checked_state(state)
        self.reference_control = vehicle.checked_control(control)
        d, m = vehicle.tangent_size, len(vehicle.control_names)
        self.Q, self.R = _weights(Q, d, "Q", False), _weights(R, m, "R", True)
        self.A, self.B = vehicle.linearize(self.reference_state, self.reference_control)
        check_stabilizable(self.A, self.B, self.Q)
        self.K, self.S = DiscreteTimeLinearQuadraticRegulator(self.A, self.B, self.Q, self.R)
        self.start_time = checks.finite(start_time, "start_time")
        self.control_bounds = _bounds(control_bounds, m)
        following = vehicle.step(self.reference_state, self.reference_control)
        self.equilibrium = bool(np.abs(vehicle.local(following, self.reference_state)).max() < 1e-12)
        self._references = [self.reference_state]
        self.DeclareVectorInputPort("state", vehicle.state_size)
        self.DeclareVectorOutputPort("control", m, self._calc_control)

    def reference(self, k):
        """x̄_k: the reference state after k steps of the vehicle under ū (x̄ itself at an equilibrium)."""
        if self.equilibrium or k <= 0:
            return self.reference_state
        while len(self._references) <= k:
            self._references.append(self.vehicle.step(self._references[-1], self.reference_control))
        return self._references[k]

    def nominal(self, k):
        """(x̄_k, ū): the reference state after k steps and the reference control (`DmocMpc`'s nominal)."""
        return self.reference(k), self.reference_control

    def cost_to_go(self, k):
        """S, the Riccati solution: δᵀSδ is the LQR's cost-to-go at any step (`DmocMpc`'s terminal weight)."""
        return self.S

    def weight(self, k):
        """Q: the weight on δ at every step (`DmocMpc`'s running weight)."""
        return self.Q

    def invariance_error(self, steps=10):
        """max |A_k − A| + |B_k − B| over the linearisations at x̄_1..x̄_steps: 0 (to rounding) when one gain
        serves the whole trim."""
        worst = 0.0
        for k in range(1, steps + 1):
            A, B = self.vehicle.linearize(self.reference(k), self.reference_control)
            worst = max(worst, float(np.abs(A - self.A).max()), float(np.abs(B - self.B).max()))
        return worst

    def control(self, state, t=0.0):
        """The control at time t for a measured state (the output port's value)."""
        k = step_index(t - self.start_time, self.vehicle.h)
        return _clip(
            self.reference_control - self.K @ self.vehicle.local(state, self.reference(k)), self.control_bounds
        )

    def _calc_control(self, context, output):
        output.SetFromVector(self.control(self.get_input_port(0).Eval(context), context.get_time()))


class Tvlqr(LeafSystem):
    """u_k = ū_k − K_k·local(x, x̄_k) along the vehicle's own trajectory from ``start`` under ``controls``, the
    gains from the discrete Riccati recursion on its tangent linearisations (module docstring).

    Args:
        vehicle: the (float) vehicle stepping at the trajectory's h (a DMOC solution's: `solution.vehicle()`).
        start: x̄_0, the state the nominal starts from.
        controls: ū_0..ū_{N−1} (N, m), held over each step.
        Q, R: running weights on δ and δu (as `TangentLqr`); Qf: the final weight (default Q).
        start_time: t₀, when the nominal is at x̄_0 (default 0).
        control_bounds: (lower, upper) the output is clipped to (default none).

    Attributes: ``states`` (the nominal x̄_0..x̄_N), ``controls``, ``gains`` (N, m, tangent_size), ``S``
    (N + 1 Riccati matrices), ``linearizations`` [(A_k, B_k)].
    """

    def __init__(self, vehicle, start, controls, Q, R, Qf=None, start_time=0.0, control_bounds=None):
        LeafSystem.__init__(self)
        self.vehicle = vehicle
        controls = np.asarray(controls, dtype=float)
        m = len(vehicle.control_names)
        if controls.ndim != 2 or controls.shape[1] != m or len(controls) < 1:
            raise ValueError(f"controls must be (N, {m}) with N ≥ 1, got shape {controls.shape}")
        self.controls = np.array([vehicle.checked_control(u) for u in controls])
        start = vehicle.checked_state(start, "start")
        self.states = vehicle.simulate(start, self.controls)
        d = vehicle.tangent_size
        self.Q, self.R = _weights(Q, d, "Q", False), _weights(R, m, "R", True)
        self.Qf = self.Q if Qf is None else _weights(Qf, d, "Qf", False)
        self.start_time = checks.finite(start_time, "start_time")
        self.control_bounds = _bounds(control_bounds, m)
        self.linearizations = [vehicle.linearize(x, u) for x, u in zip(self.states[:-1], self.controls)]
        self.gains, self.S = riccati_recursion(self.linearizations, self.Q, self.R, self.Qf)
        self.DeclareVectorInputPort("state", vehicle.state_size)
        self.DeclareVectorOutputPort("control", m, self._calc_control)

    @property
    def N(self):
        return len(self.controls)

    def nominal(self, k):
        """(x̄_k, ū_k) for k ≥ 0: past the end, x̄_N with ū_{N−1} (`DmocMpc`'s nominal)."""
        k = max(int(k), 0)
        return self.states[min(k, self.N)], self.controls[min(k, self.N - 1)]

    def cost_to_go(self, k):
        """S_k (S_N = Q_f past the end): δᵀS_kδ is the cost-to-go from step k (`DmocMpc`'s terminal weight)."""
        return self.S[min(max(int(k), 0), self.N)]

    def weight(self, k):
        """The weight on δ at step k: Q before the end, Q_f from step N on, where the nominal holds x̄_N (`DmocMpc`'s
        running weight)."""
        return self.Q if k < self.N else self.Qf

    def control(self, state, t=0.0):
        """The control at time t for a measured state (the output port's value)."""
        k = step_index(t - self.start_time, self.vehicle.h)
        reference = self.states[min(k, self.N)]
        k = min(k, self.N - 1)
        return _clip(self.controls[k] - self.gains[k] @ self.vehicle.local(state, reference), self.control_bounds)

    def _calc_control(self, context, output):
        output.SetFromVector(self.control(self.get_input_port(0).Eval(context), context.get_time()))
