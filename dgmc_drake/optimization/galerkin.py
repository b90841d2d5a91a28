"""DMOC under the Galerkin rule ("force_rule": "galerkin", `dgmc_drake.mechanics.galerkin`): the s-stage
Galerkin discrete Lagrangian (``stages=s``, default 3), of order 2s where the midpoint and nodal rules
are of order 2.

Controls c_0..c_N at the nodes with a first-order hold between them (the continuous signal is their
linear interpolation, `DiscreteTrajectory.controls_piecewise`); per segment the s − 1 internal node
vectors β_j (variables ``problem.internal``) with their s − 1 internal equations, and the node
equations μ⁻_k = μ⁺_{k−1} of that module, with the node momenta m_0..m_N as variables
(``problem.node_momenta``) so that each segment's equations read its own variables only. Effort is the
exact integral ½∫uᵀWu dt of the hold, Σ (h/6)(u_kᵀWu_k + u_kᵀWu_{k+1} + u_{k+1}ᵀWu_{k+1}). Re-simulated
on the continuous vehicle, the controls of a solution reach the goal to O(h^{2s}). Not with a
velocity_subspace.

Evaluation: a block of segments is one constraint (its Galerkin equations and reconstructions); the
Galerkin terms' Jacobian is taken by complex steps, every direction of every segment of the block in one
numpy batch (all maps are rational for τ = cay and the vehicle's `force_terms` takes complex numbers;
for τ = exp on AutoDiffXd), the reconstruction's analytically.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from dgmc_drake.mechanics.galerkin import GalerkinScheme, segment_terms, segment_terms_batch
from dgmc_drake.optimization.trajectory import straight_internal
from dgmc_drake.optimization.transcription import (
    BlockConstraint,
    DmocProblem,
    Layout,
    Scatter,
    blocks,
    named_variables,
    register,
    row_jacobians,
)

if TYPE_CHECKING:
    from typing import Any, NoReturn

    from pydrake.solvers import MathematicalProgramResult

    from dgmc_drake.optimization.trajectory import DiscreteTrajectory
    from dgmc_drake.optimization.transcription import DmocSolution


@register("galerkin")
class GalerkinProblem(DmocProblem):
    """DMOC (2.16) under the Galerkin rule (module docstring); see `DmocProblem` for the arguments."""

    controls_at_nodes = True

    def _check_rule(self, stages):
        if self.subspace is not None:
            raise ValueError("force_rule='galerkin' does not take a velocity_subspace; use 'midpoint'")
        self.scheme = GalerkinScheme(3 if stages is None else stages)

    def variables(self, kind: str, j: int = 0) -> np.ndarray:
        if kind == "beta":
            return self.internal[j]
        if kind == "m":
            return self.node_momenta[j]
        return super().variables(kind, j)

    def _add_variables(self):
        N, dim = self.N, self.group.dim
        self.internal = named_variables(
            self.prog,
            [
                [f"beta{k}_{i + 1}({j})" for i in range(self.scheme.internal_count) for j in range(dim)]
                for k in range(N)
            ],
        )
        self.node_momenta = named_variables(self.prog, [[f"m{k}({j})" for j in range(dim)] for k in range(N + 1)])
        start = self.momentum(self.start[1])
        self._start_box = self.prog.AddBoundingBoxConstraint(start, start, self.node_momenta[0])
        self._goal_box = None
        if self.goal[1] is not None:
            goal = self.momentum(self.goal[1])
            self._goal_box = self.prog.AddBoundingBoxConstraint(goal, goal, self.node_momenta[N])

    def _boundary_changed(self):
        super()._boundary_changed()
        start = self.momentum(self.start[1])
        self._start_box.evaluator().set_bounds(start, start)
        if self._goal_box is not None:
            goal = self.momentum(self.goal[1])
            self._goal_box.evaluator().set_bounds(goal, goal)

    def _local_terms(self, V, h=None):
        """The Galerkin terms of a batch of segment vectors V (B, q) = (g_j's free entries, ξ_j, c_j,
        c_{j+1}, β_j[, h]) (floats, complex or AutoDiffXd) at the step h (default the problem's; with a
        free time V's last column): (B, (s+1)k) rows (internal, μ⁻, μ⁺)."""
        p, dim, m, inner = (
            len(self._mask_index),
            self.group.dim,
            self.control_size,
            self.scheme.internal_count * self.group.dim,
        )
        batch = len(V)
        g = self.configurations(V[:, :p])
        xi, c0, c1 = V[:, p : p + dim], V[:, p + dim : p + dim + m], V[:, p + dim + m : p + dim + 2 * m]
        internal = V[:, p + dim + 2 * m : p + dim + 2 * m + inner].reshape(batch, self.scheme.internal_count, dim)
        h = V[:, -1] if self.free_time else (self.h if h is None else h)
        times = self.scheme.times

        def force(i, g_i, xi_i):
            control = (1 - times[i]) * c0 + times[i] * c1
            return self.vehicle.force_terms(g_i, xi_i, control)[0]

        r, leaving, arriving, _, _ = segment_terms_batch(
            self.group, self.map, self.inertia, force, g, xi, internal, h, self.scheme
        )
        return np.concatenate([r.reshape(batch, -1), leaving, arriving], axis=1)

    def _add_dynamics(self):
        N, dim, p = self.N, self.group.dim, len(self._mask_index)
        inner = self.scheme.internal_count * dim
        local = [("g", 0, p), ("xi", 0, dim), ("c", 0, self.control_size), ("c", 1, self.control_size)]
        local += [("beta", 0, inner)] * bool(inner) + [("h", 0, 1)] * self.free_time
        rows_galerkin = inner + 2 * dim
        rows_segment = rows_galerkin + p
        for segments in blocks(N):
            segments = list(segments)
            keys = [(kind, 0 if kind == "h" else j + d) for j in segments for kind, d, _ in local]
            keys += [(kind, j + d) for j in segments for kind, d in (("m", 0), ("m", 1), ("g", 1))]
            layout = Layout(self, keys)
            galerkin_rows = [np.arange(i * rows_galerkin, (i + 1) * rows_galerkin) for i in range(len(segments))]
            scatters = []
            for kind, d, _ in local:
                key = [(kind, 0 if kind == "h" else j + d) for j in segments]
                scatters.append((f"{kind}{d}", Scatter(layout, galerkin_rows, key)))
            leaving = [
                np.arange(i * rows_galerkin + inner, i * rows_galerkin + inner + dim) for i in range(len(segments))
            ]
            arriving = [rows + dim for rows in leaving]
            scatters.append(("m", Scatter(layout, leaving, [("m", j) for j in segments])))
            scatters.append(("m_next", Scatter(layout, arriving, [("m", j + 1) for j in segments])))
            scatters += self._reconstruction_scatters(layout, segments, len(segments) * rows_galerkin)
            evaluate = self._block_evaluation(segments, layout, local, inner)
            constraint = BlockConstraint(layout, len(segments) * rows_segment, evaluate, scatters)
            self.dynamics_bindings.append(
                constraint.add_to(self.prog, f"Galerkin segments {segments[0]}..{segments[-1]}")
            )

    def _block_evaluation(self, segments, layout, local, inner):
        """The evaluation of a block's Galerkin equations and reconstructions (`BlockConstraint`)."""
        dim = self.group.dim

        def evaluate(x, jacobian):
            parts = [
                layout.entries(self, x, segments),
                layout.values(x, "xi", segments),
                layout.values(x, "c", segments),
                layout.values(x, "c", [j + 1 for j in segments]),
            ]
            if inner:
                parts.append(layout.values(x, "beta", segments))
            if self.free_time:
                parts.append(np.full((len(segments), 1), layout.step(self, x)))
            V = np.concatenate(parts, axis=1)
            B = len(V)
            if jacobian:  # complex steps for τ = cay (rational); AutoDiffXd for exp, whose maps branch on the angle
                terms, local_jacobian = row_jacobians(
                    lambda X, rows: self._local_terms(X), V, complex_step=self.map == "cay"
                )
            else:
                terms = self._local_terms(V)
            m_here, m_next = layout.values(x, "m", segments), layout.values(x, "m", [j + 1 for j in segments])
            galerkin = terms - np.concatenate([np.zeros((B, inner)), m_here, m_next], axis=1)
            rec, rec_parts = self._reconstruction(layout, x, segments, jacobian)
            value = np.concatenate([galerkin.ravel(), rec])
            if not jacobian:
                return value
            blocks_out, at = [], 0
            for kind, d, width in local:
                blocks_out.append((f"{kind}{d}", local_jacobian[:, :, at : at + width]))
                at += width
            minus = np.broadcast_to(-np.eye(dim), (B, dim, dim))
            blocks_out += [("m", minus), ("m_next", minus)]
            return value, blocks_out + rec_parts

        return evaluate

    def _effort_terms(self, weight):
        # ½∫uᵀWu dt of the first-order hold over a segment: h · ½ [a; b]ᵀ Q [a; b], Q = [[W, W/2], [W/2, W]]/3.
        W = np.diag(weight)
        Q = np.block([[W, W / 2], [W / 2, W]]) / 3
        return [
            (Q, np.concatenate([self.controls[k][self.input_indices], self.controls[k + 1][self.input_indices]]))
            for k in range(self.N)
        ]

    def _running_variables(self, k):
        return np.concatenate(
            [self.g_variables[k - 1] if k else [], self.xi[k], self.controls[k], self.controls[k + 1], self.internal[k]]
            + ([[self.h]] if self.free_time else [])
        )

    def _running_cost(self, k, z, cost):
        p, dim, m = (len(self._mask_index) if k else 0), self.group.dim, self.control_size
        g = self.configurations(z[:p]) if k else self.start[0]
        xi, c0, c1 = z[p : p + dim], z[p + dim : p + dim + m], z[p + dim + m : p + dim + 2 * m]
        internal = z[p + dim + 2 * m : p + dim + 2 * m + self.scheme.internal_count * dim]
        h = z[-1] if self.free_time else self.h
        times = self.scheme.times

        def force(i, g_i, xi_i):
            return self.vehicle.force_terms(g_i, xi_i, (1 - times[i]) * c0 + times[i] * c1)[0]

        _, _, _, stage_g, stage_xi = segment_terms(
            self.group,
            self.map,
            self.inertia,
            force,
            g,
            xi,
            internal.reshape(self.scheme.internal_count, dim),
            h,
            self.scheme,
        )
        return h * sum(
            w * cost(gi, xii, (1 - t) * c0 + t * c1)
            for w, t, gi, xii in zip(self.scheme.weights, times, stage_g, stage_xi)
        )

    def set_initial_guess(self, trajectory: DiscreteTrajectory) -> None:
        super().set_initial_guess(trajectory)
        internal = trajectory.internal
        if internal is None or internal.shape[1] != self.scheme.internal_count:
            internal = straight_internal(self.scheme, trajectory.xi)
        if self.scheme.internal_count:
            self.prog.SetInitialGuess(self.internal, internal.reshape(self.N, -1))
        self.prog.SetInitialGuess(self.node_momenta, self.galerkin_node_momenta(trajectory, internal))

    def galerkin_node_momenta(self, trajectory: DiscreteTrajectory, internal: np.ndarray | None = None) -> np.ndarray:
        """m_0..m_N of a Galerkin-rule trajectory: each segment's μ⁻ at its first node, the last μ⁺ at node N."""
        internal = straight_internal(self.scheme, trajectory.xi) if internal is None else internal
        h = trajectory.h
        V = np.concatenate(
            [
                trajectory.g[:-1].reshape(self.N, -1)[:, self._mask_index],
                trajectory.xi,
                trajectory.controls[:-1],
                trajectory.controls[1:],
                internal.reshape(self.N, -1),
            ]
            + ([np.full((self.N, 1), h)] if self.free_time else []),
            axis=1,
        )
        terms = self._local_terms(V, h)
        dim, inner = self.group.dim, self.scheme.internal_count * self.group.dim
        leaving, arriving = terms[:, inner : inner + dim], terms[:, inner + dim :]
        return np.concatenate([leaving, arriving[-1:]])

    def trajectory_from(self, result: MathematicalProgramResult) -> DiscreteTrajectory:
        trajectory = super().trajectory_from(result)
        s, dim = self.scheme, self.group.dim
        trajectory.internal = (
            result.GetSolution(self.internal).reshape(self.N, s.internal_count, dim)
            if s.internal_count
            else np.zeros((self.N, 0, dim))
        )
        return trajectory

    def replay(self, trajectory: DiscreteTrajectory) -> NoReturn:
        raise ValueError("replay covers the midpoint rule; use trajectory.resimulate for the galerkin rule")

    def record(self, solution: DmocSolution, program: str) -> dict[str, Any]:
        record = super().record(solution, program)
        record["galerkin_stages"] = self.scheme.stages
        return record


__all__ = ["GalerkinProblem"]
