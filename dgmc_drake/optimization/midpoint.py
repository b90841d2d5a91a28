"""DMOC under the midpoint force rule (Sec. 2.4.2) and under the nodal rule (2.39).

Midpoint rule ("force_rule": "midpoint"). The thesis' midpoint rule writes the segment force as the mean
of nodal forces, ½(f_k + f_{k+1}); that map from N+1 nodal forces to N segment forces has a kernel (the
alternating mode f_k = (−1)^k c), so nodal forces are not unique. We therefore parametrise by the segment
forces themselves: F_k = F(g_k τ(hξ_k/2), ξ_k, c_k), the vehicle's own force at the segment midpoint,
split f⁻_k = f⁺_k = (h/2)F_k. This is exactly `LieGroupIntegrator`'s rule, so the vehicle's integrator
re-simulates a solution from its controls (held per segment) to rounding, the independent check the
tests make. With N+1 node equations and N segment forces the problem is well-posed and LICQ holds.

Nodal rule ("force_rule": "nodal", the rule of the indirect method's Prop. 2–3): controls c_0..c_N at the nodes,
node k receiving the impulse h F(g_k, c_k): (dτ⁻¹_{hξ_k})ᵀ𝕀ξ_k − (dτ⁻¹_{−hξ_{k−1}})ᵀ𝕀ξ_{k−1} = h F(g_k, c_k), with
the boundary momenta at the ends, and effort Σ_{k=0}^{N} (h/2) u_kᵀWu_k. A node has no one velocity, so this rule
refuses vehicles whose forces depend on it (the boat's damping).

Both evaluate the node equations and the reconstruction of a block of knots in one numpy pass, with the
analytic derivatives of `dgmc_drake.mechanics.euler_poincare` (the momenta) and of the vehicle's
`force_terms`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from pydrake.autodiffutils import AutoDiffXd

from dgmc_drake.mechanics.euler_poincare import force_along_segment, legendre, midpoint, midpoint_momenta
from dgmc_drake.optimization.transcription import BlockConstraint, DmocProblem, Layout, Scatter, blocks, register

if TYPE_CHECKING:
    from pydrake.solvers import MathematicalProgramResult

    from dgmc_drake.optimization.trajectory import DiscreteTrajectory


class LiftedKnots(DmocProblem):
    """What the midpoint and nodal rules share: blocks of knots, each one constraint holding the node
    equations of its knots and the reconstruction of their segments."""

    def _node_count(self):
        """The node equations: at 0..N, or 0..N−1 when the goal velocity is free."""
        return self.N + 1 if self.goal[1] is not None else self.N

    @property
    def _start_momentum(self):
        return self.momentum(self.start[1])

    @property
    def _goal_momentum(self):
        return None if self.goal[1] is None else self.momentum(self.goal[1])

    def _add_dynamics(self):
        self._blocks = []
        for nodes in blocks(self._node_count()):
            nodes = list(nodes)
            constraint = self._block(nodes)
            binding = constraint.add_to(self.prog, f"{self.force_rule} rule, knots {nodes[0]}..{nodes[-1]}")
            self._blocks.append((nodes, binding))
            self.dynamics_bindings.append(binding)

    @property
    def _node_rows(self):
        return self.group.dim if self.subspace is None else self.subspace.shape[1]

    def _along_blocks(self, blocks):
        """Xᵀ·blocks (B, k, c) on a velocity subspace (the node equations along 𝔥, (2.48)); else blocks."""
        return blocks if self.subspace is None else self.subspace.T @ blocks

    def node_duals(self, result: MathematicalProgramResult) -> np.ndarray:
        """The duals of the node equations at a `MathematicalProgramResult`: (nodes, rows), row k for node k."""
        rows = self._node_rows
        return np.concatenate(
            [
                np.asarray(result.GetDualSolution(binding))[: rows * len(nodes)].reshape(-1, rows)
                for nodes, binding in self._blocks
            ]
        )

    def _node_differences(self, nodes, leaving, arriving, sides):
        """outgoing − incoming at the nodes (B, k), from the segments' leaving and arriving covectors (or
        their derivatives), without the boundary momenta (`_sides`)."""
        (out, _, out_seg), (into, _, into_seg) = sides
        difference = np.zeros((len(nodes),) + leaving.shape[1:])
        difference[np.searchsorted(nodes, out)] = leaving[out_seg]
        difference[np.searchsorted(nodes, into)] -= arriving[into_seg]
        return difference

    def _node_values(self, nodes, leaving, arriving, sides, forces=None):
        """Xᵀ(outgoing − incoming [− forces]) of the nodes, the boundary momenta at the ends."""
        difference = self._node_differences(nodes, leaving, arriving, sides)
        if nodes[-1] == self.N:
            difference[-1] += self._goal_momentum
        if nodes[0] == 0:
            difference[0] -= self._start_momentum
        if forces is not None:
            difference -= forces
        return self._along(difference).ravel()

    def replay(self, trajectory: DiscreteTrajectory) -> tuple[np.ndarray, np.ndarray]:
        """(g, node covectors) from stepping the discrete dynamics forward from the start with the
        trajectory's controls (midpoint rule): each step solves its node equation for ξ_k by Newton's
        method (an AutoDiffXd Jacobian), in 𝔥 for the sub-Riemannian problem. The re-check for problems
        the vehicle's own integrator does not cover; the last covector is to be compared with the goal
        momentum P𝕀ξ(T)."""
        if self.force_rule != "midpoint":
            raise ValueError(
                f"replay covers the midpoint rule; use trajectory.resimulate for the {self.force_rule} rule"
            )
        basis = np.eye(self.group.dim) if self.subspace is None else self.subspace
        h, g, incoming = trajectory.h, [self.start[0]], self.momentum(self.start[1])
        covectors = [incoming]

        def momenta(g_k, xi, control):
            mid = midpoint(self.maps, g_k, h, xi)
            force = self.vehicle.force_terms(mid.configuration, xi, control)[0]
            return midpoint_momenta(self.maps, self.momentum_matrix, h, xi, force)

        for k, control in enumerate(trajectory.controls):
            s = basis.T @ trajectory.xi[k]
            for _ in range(50):
                seeded = np.array([AutoDiffXd(v, row) for v, row in zip(s, np.eye(len(s)))])
                residual = basis.T @ (momenta(g[-1], basis @ seeded, control).leaving - incoming)
                value = np.array([r.value() for r in residual])
                if np.abs(value).max() < 1e-13 * max(1.0, np.abs(incoming).max()):
                    break
                s = s - np.linalg.solve(np.array([r.derivatives() for r in residual]), value)
            xi = basis @ s
            g.append(g[-1] @ self.maps.tau(h * xi))
            incoming = momenta(g[-2], xi, control).arriving
            covectors.append(incoming)
        return np.array(g), np.array(covectors)

    def _effort_terms(self, weight):
        """Σ (h/2) uᵀWu over the control vectors (per segment, or per node under the nodal rule)."""
        W = np.diag(weight)
        return [(W, row[self.input_indices]) for row in self.controls]

    def _running_variables(self, k):
        controls = [self.controls[k], self.controls[k + 1]] if self.controls_at_nodes else [self.controls[k]]
        return np.concatenate(
            [self.g_variables[k - 1] if k else [], self.xi[k], *controls] + ([[self.h]] if self.free_time else [])
        )

    def _running_cost(self, k, z, cost):
        """h cost(g_k τ(hξ_k/2), ξ_k, c) with c the segment's control (the mean of its node controls under
        the nodal rule)."""
        p, dim, m = (len(self._mask_index) if k else 0), self.group.dim, self.control_size
        g = self.configurations(z[:p]) if k else self.start[0]
        xi = z[p : p + dim]
        c = z[p + dim : p + dim + m]
        if self.controls_at_nodes:
            c = (c + z[p + dim + m : p + dim + 2 * m]) / 2
        h = z[-1] if self.free_time else self.h
        return h * cost(g @ self.maps.tau(h / 2 * xi), xi, c)

    def _frame(self, nodes):
        """The bookkeeping of a block of nodes: the segments it reads (those on either side of its nodes),
        the segments it rebuilds (k < N), each segment's batch position, each node's rows, and its sides:
        for the nodes with a leaving segment (k < N) and those with an arriving one (k > 0), the nodes,
        their rows and the batch positions of those segments."""
        N, r = self.N, self._node_rows
        segments = [j for j in sorted({k - 1 for k in nodes} | set(nodes)) if 0 <= j < N]
        rebuilt = [j for j in nodes if j < N]
        where = {j: i for i, j in enumerate(segments)}
        node_rows = {k: np.arange(i * r, (i + 1) * r) for i, k in enumerate(nodes)}
        out = [k for k in nodes if k < N]
        into = [k for k in nodes if k > 0]
        sides = (
            (out, [node_rows[k] for k in out], [where[k] for k in out]),
            (into, [node_rows[k] for k in into], [where[k - 1] for k in into]),
        )
        return segments, rebuilt, where, node_rows, sides


@register("midpoint")
class MidpointProblem(LiftedKnots):
    """DMOC (2.16) under the midpoint force rule (module docstring); see `DmocProblem` for the arguments."""

    def _block(self, nodes):
        r = self._node_rows
        segments, rebuilt, where, node_rows, sides = self._frame(nodes)
        keys = (
            [(kind, j) for j in segments for kind in ("g", "xi", "c")]
            + [("g", j + 1) for j in rebuilt]
            + [("h", 0)] * self.free_time
        )
        layout = Layout(self, keys)
        (out, out_rows, out_seg), (into, into_rows, into_seg) = sides
        configuration = self.vehicle.force_depends_on_configuration
        scatters = [
            ("L_xi", Scatter(layout, out_rows, [("xi", k) for k in out])),
            ("P_xi", Scatter(layout, into_rows, [("xi", k - 1) for k in into])),
            ("L_c", Scatter(layout, out_rows, [("c", k) for k in out])),
            ("P_c", Scatter(layout, into_rows, [("c", k - 1) for k in into])),
        ]
        if configuration:
            scatters += [
                ("L_g", Scatter(layout, out_rows, [("g", k) for k in out])),
                ("P_g", Scatter(layout, into_rows, [("g", k - 1) for k in into])),
            ]
        if self.free_time:
            scatters.append(("node_h", Scatter(layout, [node_rows[k] for k in nodes], [("h", 0)] * len(nodes))))
        scatters += self._reconstruction_scatters(layout, rebuilt, len(nodes) * r)
        mask = self._mask_index
        rebuilt_at = [where[j] for j in rebuilt]

        def evaluate(x, jacobian):
            h = layout.step(self, x)
            g = layout.configurations(self, x, segments)
            xi, c = layout.values(x, "xi", segments), layout.values(x, "c", segments)
            mid = midpoint(self.maps, g, h, xi)
            F, dF_dmid_entries, dF_dxi, dF_dc = self.vehicle.force_terms(mid.configuration, xi, c)
            rec, rec_parts = self._reconstruction(layout, x, rebuilt, jacobian, g[rebuilt_at], xi[rebuilt_at])
            if not jacobian:
                terms = midpoint_momenta(self.maps, self.momentum_matrix, h, xi, F)
                return np.concatenate([self._node_values(nodes, terms.leaving, terms.arriving, sides), rec])
            if configuration:
                dF_dmid = self.group.unchecked.left_derivative(mid.configuration, dF_dmid_entries)
                force_xi, force_h = force_along_segment(mid.tangent, h, xi, dF_dmid, dF_dxi)
            else:
                force_xi, force_h = dF_dxi, np.zeros_like(F)
            terms = midpoint_momenta(self.maps, self.momentum_matrix, h, xi, F, force_xi, force_h)
            along = self._along_blocks
            half_c = -h / 2 * dF_dc  # ∂(μ⁻ − μ⁺)/∂c from either side: ∓(h/2)F in μ∓, subtracted on the arriving side
            parts = [
                ("L_xi", along(terms.leaving_xi[out_seg])),
                ("P_xi", along(-terms.arriving_xi[into_seg])),
                ("L_c", along(half_c[out_seg])),
                ("P_c", along(half_c[into_seg])),
            ]
            if configuration:
                # g_mid = g τ(hξ/2): ∂g_mid[a, c]/∂g[a, b] = τ_bc
                dF_dg = np.einsum("skac,sbc->skab", dF_dmid_entries, mid.half_step).reshape(
                    len(segments), F.shape[1], -1
                )[:, :, mask]
                parts += [("L_g", along(-h / 2 * dF_dg[out_seg])), ("P_g", along(-h / 2 * dF_dg[into_seg]))]
            if self.free_time:
                parts.append(
                    (
                        "node_h",
                        along(self._node_differences(nodes, terms.leaving_h, terms.arriving_h, sides)[:, :, None]),
                    )
                )
            return np.concatenate(
                [self._node_values(nodes, terms.leaving, terms.arriving, sides), rec]
            ), parts + rec_parts

        return BlockConstraint(layout, len(nodes) * r + len(rebuilt) * len(mask), evaluate, scatters)


@register("nodal")
class NodalProblem(LiftedKnots):
    """DMOC (2.16) under the nodal force rule (2.39) (module docstring); see `DmocProblem` for the arguments."""

    controls_at_nodes = True

    def _check_rule(self, stages):
        super()._check_rule(stages)
        if self.vehicle.force_depends_on_velocity:
            raise ValueError(
                f"force_rule 'nodal' needs forces independent of the velocity; {self.vehicle.get_name()}'s "
                "depend on it (e.g. damping): use force_rule='midpoint'"
            )

    def _block(self, nodes):
        r = self._node_rows
        segments, rebuilt, _, node_rows, sides = self._frame(nodes)
        keys = (
            [(kind, k) for k in nodes for kind in ("g", "c")]
            + [("xi", j) for j in segments]
            + [("g", j + 1) for j in rebuilt]
            + [("h", 0)] * self.free_time
        )
        layout = Layout(self, keys)
        (out, out_rows, out_seg), (into, into_rows, into_seg) = sides
        all_rows = [node_rows[k] for k in nodes]
        configuration = self.vehicle.force_depends_on_configuration
        scatters = [
            ("L_xi", Scatter(layout, out_rows, [("xi", k) for k in out])),
            ("P_xi", Scatter(layout, into_rows, [("xi", k - 1) for k in into])),
            ("F_c", Scatter(layout, all_rows, [("c", k) for k in nodes])),
        ]
        if configuration:
            scatters.append(("F_g", Scatter(layout, all_rows, [("g", k) for k in nodes])))
        if self.free_time:
            scatters.append(("node_h", Scatter(layout, all_rows, [("h", 0)] * len(nodes))))
        scatters += self._reconstruction_scatters(layout, rebuilt, len(nodes) * r)
        rest = np.zeros(self.group.dim)
        mask = self._mask_index

        def evaluate(x, jacobian):
            h = layout.step(self, x)
            xi = layout.values(x, "xi", segments)
            terms = legendre(self.maps, self.momentum_matrix, h, xi, derivatives=jacobian)
            g = layout.configurations(self, x, nodes)
            F, dF_dg, _, dF_dc = self.vehicle.force_terms(g, rest, layout.values(x, "c", nodes))
            value = self._node_values(nodes, terms.leaving, terms.arriving, sides, h * F)
            rec, rec_parts = self._reconstruction(layout, x, rebuilt, jacobian)
            if not jacobian:
                return np.concatenate([value, rec])
            along = self._along_blocks
            parts = [
                ("L_xi", along(terms.leaving_xi[out_seg])),
                ("P_xi", along(-terms.arriving_xi[into_seg])),
                ("F_c", along(-h * dF_dc)),
            ]
            if configuration:
                parts.append(("F_g", along(-h * dF_dg.reshape(len(nodes), F.shape[1], -1)[:, :, mask])))
            if self.free_time:
                d_h = self._node_differences(nodes, terms.leaving_h, terms.arriving_h, sides) - F
                parts.append(("node_h", along(d_h[:, :, None])))
            return np.concatenate([value, rec]), parts + rec_parts

        return BlockConstraint(layout, len(nodes) * r + len(rebuilt) * len(mask), evaluate, scatters)


__all__ = ["MidpointProblem", "NodalProblem"]
