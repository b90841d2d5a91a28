"""The transcription core of DMOC (2.16): variables, bounds, costs, the lifted reconstruction, the goal,
the solver call, the solution and its record. The force rules build on it (`DmocProblem` dispatches on
``force_rule``): `dgmc_drake.optimization.midpoint` (the midpoint and nodal rules) and
`dgmc_drake.optimization.galerkin`.

Constraints are Drake constraints evaluated in numpy, each over a block of consecutive knots, with
analytic Jacobians and their sparsity declared to the solver (`add_numpy_constraint`): one Python call
per block and solver evaluation, every knot of the block in one batched numpy pass.
"""

from __future__ import annotations

import copy
import re
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import MathematicalProgram, SolverOptions
from pydrake.symbolic import Variable

from dgmc_drake import checks
from dgmc_drake.lie.translations import Translations
from dgmc_drake.optimization.solvers import SOLVERS, options_for, run_solver
from dgmc_drake.optimization.trajectory import DiscreteTrajectory, rebuilt_vehicle, steps_at
from dgmc_drake.vehicles import LieGroupVehicle

if TYPE_CHECKING:
    from collections.abc import Callable, Iterable, Mapping, Sequence
    from typing import Any

    from numpy.typing import ArrayLike
    from pydrake.solvers import Binding, Constraint, Cost, MathematicalProgramResult

    from dgmc_drake.lie.group import LieGroup
    from dgmc_drake.vehicles import VehicleSystem

FORCE_RULES = ("midpoint", "nodal", "galerkin")
KNOTS_PER_CONSTRAINT = 8
"""Knots per numpy constraint: one Python call per block amortises numpy's per-call cost over its knots,
while the solver's AutoDiffXd input grows with the block (the sizes measured: docs/optimization.md)."""

_RULES = {}
"""force rule name → its problem class, filled by the rule modules."""


def register(name: str) -> Callable[[type], type]:
    """Class decorator: the `DmocProblem` subclass for ``force_rule=name``."""

    def decorate(cls):
        _RULES[name] = cls
        cls.force_rule = name
        return cls

    return decorate


# ---------------------------------------------------------------------- numpy constraints in Drake
class NumpyConstraint:
    """A Drake constraint function from ``evaluate(x, jacobian)``, which returns the value (rows,) for
    ``jacobian=False`` and (value, ∂value/∂x (rows, len(x))) otherwise. On AutoDiffXd input the Jacobian
    is chained with the input's gradient (skipped when that is the identity, as solvers pass it)."""

    def __init__(self, evaluate: Callable[[np.ndarray, bool], Any]) -> None:
        self.evaluate = evaluate
        self._eye = None

    def __call__(self, z: np.ndarray) -> np.ndarray:
        if z.dtype != object:
            return self.evaluate(np.asarray(z, dtype=float), False)
        value, jacobian = self.evaluate(ExtractValue(z).reshape(-1), True)
        gradient = ExtractGradient(z)
        if self._eye is None or self._eye.shape != gradient.shape:
            self._eye = np.eye(*gradient.shape)
        if not np.array_equal(gradient, self._eye):
            jacobian = jacobian @ gradient
        return InitializeAutoDiff(value, jacobian).reshape(-1)


def add_numpy_constraint(
    prog: MathematicalProgram,
    evaluate: Callable[[np.ndarray, bool], Any],
    variables: np.ndarray,
    lower: ArrayLike,
    upper: ArrayLike,
    sparsity: np.ndarray | None = None,
    description: str | None = None,
) -> Binding[Constraint]:
    """Adds lower ≤ evaluate(x) ≤ upper over ``variables`` (`NumpyConstraint`), with the nonzeros of its
    Jacobian declared as ``sparsity`` (a boolean (rows, len(variables)) array; None: dense)."""
    binding = prog.AddConstraint(
        NumpyConstraint(evaluate), np.asarray(lower, float), np.asarray(upper, float), variables
    )
    if sparsity is not None:
        rows, columns = np.nonzero(sparsity)
        binding.evaluator().SetGradientSparsityPattern(list(zip(rows.tolist(), columns.tolist())))
    if description:
        binding.evaluator().set_description(description)
    return binding


def blocks(count: int, size: int = KNOTS_PER_CONSTRAINT) -> list[range]:
    """[range] of consecutive indices 0..count−1 in blocks of at most ``size``."""
    return [range(start, min(start + size, count)) for start in range(0, count, size)]


# ---------------------------------------------------------------------- named decision variables
_new_variable = np.frompyfunc(Variable, 1, 1)
"""Variable(name) over an array of names (continuous, Variable's default type)."""


def named_variables(prog: MathematicalProgram, names: ArrayLike) -> np.ndarray:
    """Continuous decision variables named ``names`` (an array of str; the result has its shape), added
    to ``prog`` in column-major order, the order of ``NewContinuousVariables``: the solvers see the same
    program as with Drake's own names."""
    names = np.asarray(names, dtype=object)
    variables = np.asarray(_new_variable(names), dtype=object).reshape(names.shape)
    if variables.size:
        prog.AddDecisionVariables(variables.ravel(order="F"))
    return variables


def configuration_blocks(group: LieGroup) -> tuple[int | None, int | None]:
    """(r, d): g's rotation block is g[:r, :r] and its position g[:d, n−1]; either None when the group
    has none (SE(2): (2, 2), SE(3): (3, 3), SO(3): (3, None), Rᵈ: (None, d), other groups (None, None))."""
    n = group.n
    if group.name in ("SE2", "SE3"):
        return n - 1, n - 1
    if group.name == "SO3":
        return 3, None
    if isinstance(group, Translations):
        return None, n - 1
    return None, None


def configuration_entry_name(group: LieGroup, k: int, entry: int) -> str:
    """The name of g_k's flat entry ``entry`` (row-major): 'g{k}_R(a,b)' in the rotation block,
    'g{k}_p(a)' in the position column, 'g{k}(a,b)' otherwise."""
    n = group.n
    a, b = divmod(int(entry), n)
    r, d = configuration_blocks(group)
    if r is not None and a < r and b < r:
        return f"g{k}_R({a},{b})"
    if d is not None and b == n - 1 and a < d:
        return f"g{k}_p({a})"
    return f"g{k}({a},{b})"


# ---------------------------------------------------------------------- checks shared by the rules
def velocity_subspace_basis(basis: ArrayLike | None, dim: int) -> tuple[np.ndarray, np.ndarray] | tuple[None, None]:
    """(orthonormal basis of 𝔥 (k, m), of 𝔥⊥ (k, k−m)) from the columns of ``basis``, or (None, None)."""
    if basis is None:
        return None, None
    basis = np.asarray(basis, dtype=float)
    if basis.ndim != 2 or basis.shape[0] != dim or not 0 < basis.shape[1] < dim or not np.all(np.isfinite(basis)):
        raise ValueError(
            f"velocity_subspace must be a finite ({dim}, m) matrix with 0 < m < {dim}, got shape {basis.shape}"
        )
    Q, R = np.linalg.qr(basis, mode="complete")
    m = basis.shape[1]
    if np.abs(np.diag(R)[:m]).min() < 1e-9 * max(1.0, np.abs(basis).max()):
        raise ValueError(f"velocity_subspace: the columns must be linearly independent, got {basis.tolist()}")
    return Q[:, :m], Q[:, m:]


def free_entries(group: LieGroup) -> np.ndarray:
    """Mask of the entries of a group element that vary: the nonzero pattern of the algebra's basis closed
    under products (exp is a power series), e.g. all but the constant last row of SE(n)."""
    pattern = np.any(group.basis != 0, axis=0)
    while True:
        grown = pattern | ((pattern.astype(int) @ pattern.astype(int)) > 0)
        if np.array_equal(grown, pattern):
            return pattern
        pattern = grown


def bounds_pair(
    value: tuple[ArrayLike, ArrayLike] | None, size: int, name: str, default: float
) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) arrays of length `size` from None, a pair of scalars or a pair of arrays."""
    if value is None:
        return np.full(size, -default), np.full(size, default)
    try:
        lower, upper = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a (lower, upper) pair, got {value!r}") from None
    try:
        lower = np.broadcast_to(np.asarray(lower, dtype=float), (size,)).copy()
        upper = np.broadcast_to(np.asarray(upper, dtype=float), (size,)).copy()
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be scalars or vectors of length {size}, got {value!r}") from None
    if np.any(np.isnan(lower)) or np.any(np.isnan(upper)):
        raise ValueError(f"{name} must not contain NaN, got {value!r}")
    if np.any(lower > upper):
        raise ValueError(f"{name}: lower bound exceeds upper bound: {lower.tolist()} > {upper.tolist()}")
    return lower, upper


def goal_error(group: LieGroup, goal: np.ndarray, g: np.ndarray) -> np.ndarray:
    """vee((E − E⁻¹)/2) with E = goal⁻¹ g: n equations, zero at g = goal (and only at rotations by π
    otherwise, far from any guess); any scalar type, complex included."""
    maps = group.unchecked
    E = maps.inverse(goal) @ g
    return maps.vee((E - maps.inverse(E)) / 2)


def checked_state(
    group: LieGroup, state: tuple[ArrayLike | None, ArrayLike | None], name: str, allow_free: bool
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(g, ξ) of floats from a (configuration, velocity) pair, either None where ``allow_free``; a
    `ValueError` naming ``name`` otherwise."""
    try:
        g, xi = state
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a (configuration, velocity) pair, got {state!r}") from None
    if (g is None or xi is None) and not allow_free:
        raise ValueError(f"{name} must fix both the configuration and the velocity")
    if g is not None:
        g = group.checked_element(checks.moderate(g, f"{name} configuration"), f"{name} configuration")
        checks.float_only(g, f"{name} configuration", "DMOC")
        if g.ndim != 2:
            raise ValueError(f"{name} configuration must be one group element, got shape {g.shape}")
    if xi is not None:
        xi = group.checked_algebra(checks.moderate(xi, f"{name} velocity"), f"{name} velocity")
        checks.float_only(xi, f"{name} velocity", "DMOC")
        if xi.ndim != 1:
            raise ValueError(f"{name} velocity must be one vector of shape ({group.dim},), got shape {xi.shape}")
    return g, xi


_COMPLEX_STEP = 1e-30
"""The imaginary step of complex-step derivatives: f'(x) = Im f(x + iε)/ε to rounding for any tiny ε."""


def row_jacobians(
    function: Callable[[np.ndarray, np.ndarray], np.ndarray], V: np.ndarray, complex_step: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """(f (B, r), ∂f_b/∂V_b (B, r, q)) of a function applied row by row to a batch V (B, q).
    ``function(X, rows)`` maps samples X (S, q) to (S, r), sample s belonging to row ``rows[s]`` (so the
    function can pick that row's own data). By complex steps, every direction of every row in one batch
    (the function must take complex numbers: rational maps), or on AutoDiffXd, each row seeded with its
    own q directions, also in one batch."""
    B, q = V.shape
    if complex_step:
        X = np.concatenate([V[:, None, :].astype(complex), V[:, None, :] + 1j * _COMPLEX_STEP * np.eye(q)], axis=1)
        out = function(X.reshape(B * (q + 1), q), np.repeat(np.arange(B), q + 1)).reshape(B, q + 1, -1)
        return out[:, 0].real, np.swapaxes(out[:, 1:].imag, 1, 2) / _COMPLEX_STEP
    out = function(np.array([InitializeAutoDiff(v).reshape(-1) for v in V], dtype=object), np.arange(B))
    values, jacobians = zip(*(checks.values_and_jacobian(row, q) for row in out))
    return np.array(values), np.array(jacobians)


class GuessPenetrationWarning(UserWarning):
    """`DmocProblem.solve`: the initial guess penetrates obstacles of the program's clearance constraints."""


@dataclass
class GuessPenetration:
    """Where an initial guess penetrates obstacles: ``where`` the clearance bindings' places (their
    descriptions without "clearance ", e.g. "knot 5"), ``deepest`` the most negative signed distance (m)
    and ``deepest_at`` its place, ``constrained`` how many clearance bindings the program has."""

    where: list
    deepest: float
    deepest_at: str
    constrained: int

    @property
    def message(self) -> str:
        """The warning's text: where, how deep, and the remedies."""
        return (
            f"the initial guess penetrates obstacles at {_places(self.where)} ({len(self.where)} of {self.constrained} "
            f"clearance constraints), deepest {self.deepest:.3g} m at {self.deepest_at}: {self.hint}"
        )

    @property
    def failure_note(self) -> str:
        """What the status of a solve that failed at an infeasible point adds."""
        return (
            f"the initial guess penetrated obstacles (deepest {self.deepest:.3g} m at {self.deepest_at}): {self.hint}"
        )

    @property
    def hint(self) -> str:
        """The remedies, for a failed solve's status."""
        return (
            "a guess through an obstacle often ends infeasible (SNOPT) or in long IPOPT runs; start around the "
            "obstacles with dgmc_drake.optimization.initialization.through_points(problem, points) or deform them "
            "by continuation (dgmc_drake.homotopy.solve_by_continuation)"
        )


def _places(where):
    """'knots 3..5, 9' from ['knot 3', 'knot 4', 'knot 5', 'knot 9'] (other places listed as they are)."""
    kinds, other = {}, []
    for place in where:
        match = re.fullmatch(r"(\w+) (\d+)", place)
        if match:
            kinds.setdefault(match.group(1), []).append(int(match.group(2)))
        else:
            other.append(place)
    parts = []
    for kind, numbers in kinds.items():
        runs, numbers = [], sorted(set(numbers))
        for number in numbers:
            if runs and number == runs[-1][1] + 1:
                runs[-1][1] = number
            else:
                runs.append([number, number])
        text = ", ".join(f"{a}" if a == b else f"{a}..{b}" for a, b in runs)
        parts.append(f"{kind}{'s' if len(numbers) > 1 else ''} {text}")
    return "; ".join(parts + other)


def guess_penetration(prog: MathematicalProgram, x: np.ndarray) -> GuessPenetration | None:
    """A `GuessPenetration` if the program's clearance constraints (bindings whose description starts
    with "clearance") are negative at the values x somewhere, else None (also without such
    constraints; bindings whose variables have no finite values in x are skipped)."""
    where, deepest, deepest_at, constrained = [], np.inf, None, 0
    for binding in prog.GetAllConstraints():
        description = binding.evaluator().get_description()
        if not description.startswith("clearance"):
            continue
        constrained += 1
        if not np.all(np.isfinite(x[prog.FindDecisionVariableIndices(binding.variables())])):
            continue
        try:
            values = np.atleast_1d(prog.EvalBinding(binding, x))
        except (RuntimeError, ValueError):  # a guess the constraint cannot evaluate: the solver will say so
            continue
        if not np.all(np.isfinite(values)) or values.min() >= 0:
            continue
        place = description[len("clearance") :].strip() or description
        where.append(place)
        if values.min() < deepest:
            deepest, deepest_at = float(values.min()), place
    return GuessPenetration(where, deepest, deepest_at, constrained) if where else None


@dataclass
class DmocSolution:
    """What `DmocProblem.solve` returns.

    ``success`` is the solver's own verdict (SNOPT info 1; IPOPT success or stop at an acceptable point)
    *and* our re-check: the largest violation of any constraint of the program, evaluated on the returned
    point, is within ``tolerance``. ``iterations`` are major iterations (SNOPT) or iterations (IPOPT),
    parsed from the solver's log. ``h`` is the time step the program was solved at (T/N for a given
    duration, the solved step for a free one), which need not be the vehicle's own ``h``: `vehicle()` is
    the vehicle stepping at it. ``guess_penetration`` is the `GuessPenetration` of the initial guess, or
    None (see `DmocProblem.solve`). ``problem`` is the problem solved; ``states`` the full state per knot
    of a `DiscreteUpdateProblem` solution (None for DMOC's).
    """

    success: bool
    status: str
    solver: str
    iterations: int
    solve_time_s: float
    cost: float
    max_constraint_violation: float
    trajectory: DiscreteTrajectory
    result: object = field(repr=False)
    h: float = None
    guess_penetration: GuessPenetration = None
    source_vehicle: object = field(default=None, repr=False)
    vehicle_parameters: dict = field(default=None, repr=False)
    problem: object = field(default=None, repr=False)
    states: np.ndarray = field(default=None, repr=False)

    def __post_init__(self):
        if self.h is None and self.trajectory is not None:
            self.h = self.trajectory.h

    def vehicle(self) -> VehicleSystem:
        """A new vehicle of the solved model (the parameters at solve time) stepping at the solution's
        ``h``: its `simulate` and its LeafSystem reproduce a midpoint-rule trajectory from the controls,
        where the problem's vehicle, stepping at its own h, may not (`trajectory.resimulate` covers every
        rule at the solution's h)."""
        if self.source_vehicle is None:
            raise ValueError("this DmocSolution has no vehicle to rebuild (source_vehicle is None)")
        if self.vehicle_parameters is None and steps_at(self.source_vehicle, self.h):
            return self.source_vehicle
        return rebuilt_vehicle(self.source_vehicle, self.h, self.vehicle_parameters)

    def solver_fields(self) -> dict[str, Any]:
        """The solver's figures as result-file fields (docs/results.md), shared by the problems' records."""
        return {
            "solver": self.solver,
            "success": self.success,
            "status": self.status,
            "iterations": self.iterations,
            "solve_time_s": self.solve_time_s,
            "cost": self.cost,
            "max_constraint_violation": self.max_constraint_violation,
        }

    def check_vehicle(self, vehicle: VehicleSystem) -> VehicleSystem:
        """Raises `StepMismatchError` if ``vehicle`` steps at another h than the solution (see
        `DiscreteTrajectory.check_vehicle`); returns ``vehicle`` otherwise."""
        return self.trajectory.check_vehicle(vehicle)


class DmocProblem:
    """The direct DMOC problem for a Lie-group vehicle (`RigidBody`, `Boat`, `Helicopter`, `PointMass`).

    Args:
        vehicle: the vehicle; its group, inertia, map (τ) and `force_terms` define the discrete dynamics.
        N: number of segments (≥ 2).
        start: (g(0), ξ(0)), fixed. A configuration is an (n, n) group element.
        goal: (g(T), ξ(T)); either entry may be None (free), or goal=None for both free.
        h: fixed time step (default ``vehicle.h``); or give ``duration``.
        duration: a fixed final time T (h = T/N), or a pair (T_min, T_max) for a free final time (h is
            then a variable). Either way the program steps at its own h, not ``vehicle.h``: re-simulate
            a solution with `DmocSolution.vehicle()` (the vehicle at the solved h) or
            `DiscreteTrajectory.resimulate`, which steps at the trajectory's h.
        effort_weight: W, a scalar or a vector over the inputs (default 1); 0 drops the effort cost.
        time_weight: weight on the final time N h (default 0).
        velocity_bounds, control_bounds: (lower, upper), scalars or vectors (±inf allowed).
        force_rule: "midpoint", "nodal" or "galerkin"; ``DmocProblem(...)`` returns the rule's class
            (`MidpointProblem`, `NodalProblem`, `GalerkinProblem`).
        stages: the Galerkin rule's s (order 2s; default 3); only with force_rule="galerkin".
        velocity_subspace: a (k, m) matrix whose columns span 𝔥 ⊂ 𝔤 (m < k): the sub-Riemannian problem
            of Sec. 2.8, ξ_k ∈ 𝔥. Its momenta are μ = P𝕀ξ with P the orthogonal projection onto 𝔥
            (2.50), the node equations hold along 𝔥 only (2.48), and force components along 𝔥⊥ are
            taken up by the constraint reactions. `replay` re-simulates such a solution.

    Built once, a problem is solved again for new boundary states (`set_start`, `set_goal`) and bounds
    (`set_velocity_bounds`, `set_control_bounds`) without rebuilding its program; the vehicle's force
    model is read at every evaluation, so e.g. `Boat.set_wind` changes the program too.

    Your own costs and constraints go on ``prog`` through the accessors `configuration(k)`,
    `position(k)`, `rotation(k)` (knots k = 0..N; k = 0 is the fixed start, floats), `velocity(k)`
    (segments 0..N−1), `control(k)` (segments, or nodes 0..N under the nodal and Galerkin rules) and
    `time_step()`; negative k count from the end. The decision variables are named for what they are:
    'g{k}_R(a,b)' and 'g{k}_p(a)' the rotation and position entries of g_k (k = 1..N; 'g{k}(a,b)' for
    other groups), 'xi{k}(j)' ξ_k's component j, 'c{k}(name)' control ``name`` of c_k, 'h' the free step,
    and under the Galerkin rule 'beta{k}_{i}(j)' β_i of segment k and 'm{k}(j)' node k's momentum.
    """

    force_rule = None

    def __new__(cls, *args, force_rule="midpoint", **kwargs):
        if cls is DmocProblem:
            if not _RULES:
                import dgmc_drake.optimization.direct  # noqa: F401  (registers the rules)
            if force_rule not in FORCE_RULES:
                raise ValueError(f"force_rule must be one of {FORCE_RULES}, got {force_rule!r}")
            cls = _RULES[force_rule]
        return object.__new__(cls)

    def __init__(
        self,
        vehicle: LieGroupVehicle,
        N: int,
        start: tuple[ArrayLike, ArrayLike],
        goal: tuple[ArrayLike | None, ArrayLike | None] | None = None,
        *,
        h: float | None = None,
        duration: float | tuple[float, float] | None = None,
        effort_weight: ArrayLike = 1.0,
        time_weight: float = 0.0,
        velocity_bounds: tuple[ArrayLike, ArrayLike] | None = None,
        control_bounds: tuple[ArrayLike, ArrayLike] | None = None,
        force_rule: str | None = None,
        velocity_subspace: ArrayLike | None = None,
        stages: int | None = None,
    ) -> None:
        if force_rule not in (None, self.force_rule):
            raise ValueError(
                f"{type(self).__name__} poses force_rule={self.force_rule!r}, got force_rule={force_rule!r}"
            )
        if not isinstance(vehicle, LieGroupVehicle):
            raise TypeError(f"DmocProblem needs a Lie-group vehicle (float), got {type(vehicle).__name__}")
        integrator = vehicle.integrator
        self.vehicle = vehicle
        self.group = group = vehicle.group
        self.N = N = checks.segments(N, "N")
        self.nodal, self.galerkin = self.force_rule == "nodal", self.force_rule == "galerkin"
        self.map = integrator.tau.name
        self.maps = group.unchecked.tau(self.map)
        self.inertia = integrator.inertia
        self.start = checked_state(group, start, "start", allow_free=False)
        self.goal = checked_state(group, (None, None) if goal is None else goal, "goal", allow_free=True)
        self.prog = prog = MathematicalProgram()

        names = list(vehicle.control_names)
        self.control_size = len(names)
        self.parameter_indices = np.array([names.index(p) for p in vehicle.control_parameter_names], dtype=int)
        self.input_indices = np.array([i for i in range(len(names)) if i not in set(self.parameter_indices)], dtype=int)

        self.free_time = duration is not None and np.ndim(duration) == 1
        if self.free_time:
            if h is not None:
                raise ValueError("give either h or a free duration (T_min, T_max), not both")
            try:
                t_min, t_max = (float(v) for v in duration)
            except (TypeError, ValueError):
                raise ValueError(f"duration must be a number or a (T_min, T_max) pair, got {duration!r}") from None
            t_min, t_max = checks.positive(t_min, "duration T_min"), checks.positive(t_max, "duration T_max")
            if not t_min <= t_max:
                raise ValueError(f"duration bounds must satisfy 0 < T_min <= T_max, got {duration!r}")
            self.h = named_variables(prog, ["h"])[0]
            self.h_bounds = (t_min / N, t_max / N)
            prog.AddBoundingBoxConstraint(*self.h_bounds, self.h)
        else:
            if duration is not None and h is not None:
                raise ValueError("give either h or duration, not both")
            if duration is not None:
                h = checks.positive(duration, "duration") / N
            self.h = checks.time_step(
                vehicle.h if h is None else h, "h (duration / N)" if duration is not None else "h"
            )
            self.h_bounds = (self.h, self.h)

        self.subspace, self.complement = velocity_subspace_basis(velocity_subspace, group.dim)
        self._check_in_subspace("start", self.start[1])
        self._check_in_subspace("goal", self.goal[1])
        self._projector = None if self.subspace is None else self.subspace @ self.subspace.T
        self.momentum_matrix = self.inertia if self.subspace is None else self._projector @ self.inertia
        self._check_rule(stages)

        self.xi = named_variables(prog, [[f"xi{k}({j})" for j in range(group.dim)] for k in range(N)])
        self.controls = named_variables(prog, [[f"c{k}({name})" for name in names] for k in range(self.control_knots)])
        self.mask = free_entries(group)
        self._mask_index = np.flatnonzero(self.mask.ravel())
        self.g_variables = named_variables(
            prog, [[configuration_entry_name(group, k, e) for e in self._mask_index] for k in range(1, N + 1)]
        )
        self.g = [self.start[0]] + list(self.configurations(self.g_variables))
        if self.complement is not None:
            for k in range(N):
                prog.AddLinearEqualityConstraint(self.complement.T, np.zeros(self.complement.shape[1]), self.xi[k])

        self.velocity_bounds = bounds_pair(velocity_bounds, group.dim, "velocity_bounds", np.inf)
        self.control_bounds = bounds_pair(control_bounds, self.control_size, "control_bounds", np.inf)
        self._velocity_box = prog.AddBoundingBoxConstraint(
            np.tile(self.velocity_bounds[0], N), np.tile(self.velocity_bounds[1], N), self.xi.ravel()
        )
        knots = self.control_knots
        self._control_box = prog.AddBoundingBoxConstraint(
            np.tile(self.control_bounds[0], knots), np.tile(self.control_bounds[1], knots), self.controls.ravel()
        )
        self._add_variables()
        self.dynamics_bindings = []  # the rules' block constraints: node equations and reconstructions
        self._add_dynamics()
        self.goal_binding = None
        if self.goal[0] is not None:
            self.goal_binding = add_numpy_constraint(
                prog,
                self._goal_constraint,
                self.g_variables[N - 1],
                np.zeros(group.dim),
                np.zeros(group.dim),
                description="goal configuration",
            )
        self._add_costs(effort_weight, time_weight)

    # ------------------------------------------------------------------ named access to the variables
    def _checked_index(self, k, count, what, kind):
        """k as 0..count−1 (negative k counted from the end), or an error naming ``what`` and the range."""
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
            raise TypeError(f"{what}: k must be an integer {kind} index, got {k!r}")
        if not -count <= k < count:
            raise IndexError(f"{what}: k must be a {kind} 0..{count - 1} (or -{count}..-1), got {k}")
        return int(k) % count

    def configuration(self, k: int, what: str = "configuration") -> np.ndarray:
        """g_k (n, n) at knot k = 0..N: entries are decision variables where the group varies, floats
        where it is constant; at k = 0 the fixed start (floats). ``what`` names the caller in errors."""
        return np.array(self.g[self._checked_index(k, self.N + 1, what, "knot")], copy=True)

    def position(self, k: int) -> np.ndarray:
        """The position of g_k (knot k = 0..N): g[:d, n−1], d = 2 (SE(2), R²) or 3 (SE(3), R³)."""
        _, d = configuration_blocks(self.group)
        if d is None:
            raise ValueError(f"position: {self.group.name} configurations have no position (use configuration(k))")
        return self.configuration(k, "position")[:d, self.group.n - 1]

    def rotation(self, k: int) -> np.ndarray:
        """The rotation of g_k (knot k = 0..N): the (2, 2) heading rotation of SE(2), the (3, 3) of SE(3)
        and SO(3)."""
        r, _ = configuration_blocks(self.group)
        if r is None:
            raise ValueError(f"rotation: {self.group.name} configurations have no rotation (use configuration(k))")
        return self.configuration(k, "rotation")[:r, :r]

    def velocity(self, k: int) -> np.ndarray:
        """ξ_k (dim,), the body velocity of segment k = 0..N−1 (g_{k+1} = g_k τ(hξ_k))."""
        return self.xi[self._checked_index(k, self.N, "velocity", "segment")]

    def control(self, k: int) -> np.ndarray:
        """c_k (m,), the full control vector (``vehicle.control_names``) of segment k = 0..N−1, or of node
        k = 0..N under the nodal and Galerkin rules."""
        kind = "node" if self.controls_at_nodes else "segment"
        return self.controls[self._checked_index(k, self.control_knots, "control", kind)]

    def time_step(self) -> float | Variable:
        """h: the decision variable for a free final time, else the fixed step (a float, T/N for a given
        duration, which need not be ``vehicle.h``)."""
        return self.h

    # ------------------------------------------------------------------ the rules' parts
    controls_at_nodes = False
    """Whether the rule's controls sit at the N + 1 nodes (nodal, Galerkin) rather than on the N segments."""

    @property
    def control_knots(self) -> int:
        """Number of control vectors: N, or N + 1 for controls at the nodes."""
        return self.N + self.controls_at_nodes

    def variables(self, kind: str, j: int = 0) -> np.ndarray:
        """The decision variables of one kind at knot or segment j: "g" (g_j's free entries, j ≥ 1), "xi",
        "c" (controls), "h" (free time); the rules add their own."""
        if kind == "g":
            return self.g_variables[j - 1]
        if kind == "xi":
            return self.xi[j]
        if kind == "c":
            return self.controls[j]
        if kind == "h":
            return np.array([self.h])
        raise KeyError(kind)

    def _check_rule(self, stages):
        """Rule-specific checks of the arguments."""
        if stages is not None:
            raise ValueError(f"stages applies to force_rule='galerkin' only, got force_rule={self.force_rule!r}")

    def _add_variables(self):
        """The rule's own variables (none by default)."""

    def _add_dynamics(self):
        raise NotImplementedError

    def _effort_terms(self, weight):
        """[(Q, variables)]: the effort ½∫uᵀWu dt in the rule's quadrature as Σ h · ½ xᵀQx (rules)."""
        raise NotImplementedError

    def _running_variables(self, k):
        """The variables segment k's running cost reads (rules)."""
        raise NotImplementedError

    def _running_cost(self, k, z, cost):
        """h · Σ_stages w cost(g, ξ, c) of segment k at the values z of `_running_variables` (rules)."""
        raise NotImplementedError

    # ------------------------------------------------------------------ configurations and the goal
    def configurations(self, entries: ArrayLike) -> np.ndarray:
        """Group elements (..., n, n) from the free entries (..., p) of `g_variables` (any scalar type,
        decision variables included)."""
        entries = np.asarray(entries)
        n = self.group.n
        G = np.empty(entries.shape[:-1] + (n * n,), dtype=np.result_type(entries, np.float64))
        G[...] = np.eye(n).ravel()
        G[..., self._mask_index] = entries
        return G.reshape(entries.shape[:-1] + (n, n))

    def _goal_constraint(self, x, jacobian):
        """goal_error(g_N) with g_N from its free entries; Jacobian by complex steps (it is rational)."""
        function = lambda X, rows=None: self.terminal_error(self.configurations(X))  # noqa: E731
        if not jacobian:
            return function(x)
        value, derivative = row_jacobians(function, x[None])
        return value[0], derivative[0]

    def terminal_error(self, g_N: np.ndarray) -> np.ndarray:
        """`goal_error` of g_N against the goal configuration."""
        return goal_error(self.group, self.goal[0], g_N)

    def momentum(self, xi: ArrayLike) -> np.ndarray:
        """𝕀ξ, or P𝕀ξ in the sub-Riemannian case (2.50)."""
        return self.momentum_matrix @ xi

    def _along(self, covector):
        """The node equations' components: all of them, or those along 𝔥 (2.48)."""
        return covector if self.subspace is None else covector @ self.subspace

    def _reconstruction_scatters(self, layout, rebuilt, offset):
        """The scatters of the reconstruction rows of the segments ``rebuilt``, from row ``offset``."""
        p, n = len(self._mask_index), self.group.n
        rows = [np.arange(offset + i * p, offset + (i + 1) * p) for i in range(len(rebuilt))]
        # ∂(g τ)_{ac}/∂g_{eb} vanishes off a = e
        structure = (
            np.einsum("ae,bc->aceb", np.eye(n), np.ones((n, n))).reshape(n * n, n * n)[self._mask_index][
                :, self._mask_index
            ]
            != 0
        )
        scatters = [
            ("rec_next", Scatter(layout, rows, [("g", j + 1) for j in rebuilt])),
            ("rec_g", Scatter(layout, rows, [("g", j) for j in rebuilt], structure)),
            ("rec_xi", Scatter(layout, rows, [("xi", j) for j in rebuilt])),
        ]
        if self.free_time:
            scatters.append(("rec_h", Scatter(layout, rows, [("h", 0)] * len(rebuilt))))
        return scatters

    def _reconstruction(self, layout, x, rebuilt, jacobian, g=None, xi=None):
        """(values, Jacobian parts) of the reconstruction of the segments ``rebuilt``; their g_j and ξ_j
        are gathered from x unless given."""
        if not rebuilt:
            return np.zeros(0), []
        h = layout.step(self, x)
        g = layout.configurations(self, x, rebuilt) if g is None else g
        xi = layout.values(x, "xi", rebuilt) if xi is None else xi
        g_next = layout.configurations(self, x, [j + 1 for j in rebuilt])
        value, d_g, d_xi, d_h = reconstruction_terms(self, g, xi, h, g_next)
        if not jacobian:
            return value.ravel(), []
        p = len(self._mask_index)
        parts = [("rec_next", np.broadcast_to(np.eye(p), (len(rebuilt), p, p))), ("rec_g", d_g), ("rec_xi", d_xi)]
        if self.free_time:
            parts.append(("rec_h", d_h[:, :, None]))
        return value.ravel(), parts

    # ------------------------------------------------------------------ building once, solving many
    def set_start(self, start: tuple[ArrayLike, ArrayLike]) -> None:
        """A new start (g(0), ξ(0)) for the program as built. The initial guess is cleared, so that `solve`
        interpolates a new one unless given one."""
        self.start = checked_state(self.group, start, "start", allow_free=False)
        self._check_in_subspace("start", self.start[1])
        self.g[0] = self.start[0]
        self._boundary_changed()

    def set_goal(self, goal: tuple[ArrayLike | None, ArrayLike | None] | None) -> None:
        """A new goal (g(T), ξ(T)): each entry fixed or free as when the problem was built. The initial
        guess is cleared, as by `set_start`."""
        new = checked_state(self.group, (None, None) if goal is None else goal, "goal", allow_free=True)
        for index, name in ((0, "configuration"), (1, "velocity")):
            if (new[index] is None) != (self.goal[index] is None):
                raise ValueError(
                    f"the problem was built with a {'free' if self.goal[index] is None else 'fixed'} goal {name}; "
                    "build a new problem to change that"
                )
        self._check_in_subspace("goal", new[1])
        self.goal = new
        self._boundary_changed()

    def _check_in_subspace(self, name, velocity):
        if velocity is not None and self.complement is not None and np.abs(self.complement.T @ velocity).max() > 1e-9:
            raise ValueError(f"{name} velocity {velocity.tolist()} is not in the velocity_subspace")

    def _boundary_changed(self):
        """Clears the initial guess; rules that keep boundary data outside their constraint functions
        update it here too."""
        self.prog.SetInitialGuessForAllVariables(np.full(self.prog.num_vars(), np.nan))

    def set_velocity_bounds(self, bounds: tuple[ArrayLike, ArrayLike] | None) -> None:
        """New bounds (lower, upper) on every ξ_k."""
        self.velocity_bounds = bounds_pair(bounds, self.group.dim, "velocity_bounds", np.inf)
        self._velocity_box.evaluator().set_bounds(
            np.tile(self.velocity_bounds[0], self.N), np.tile(self.velocity_bounds[1], self.N)
        )

    def set_control_bounds(self, bounds: tuple[ArrayLike, ArrayLike] | None) -> None:
        """New bounds (lower, upper) on every control vector."""
        self.control_bounds = bounds_pair(bounds, self.control_size, "control_bounds", np.inf)
        knots = self.control_knots
        self._control_box.evaluator().set_bounds(
            np.tile(self.control_bounds[0], knots), np.tile(self.control_bounds[1], knots)
        )

    # ------------------------------------------------------------------ costs
    def _add_costs(self, effort_weight, time_weight):
        weight = checks.nonnegative(effort_weight, "effort_weight", (len(self.input_indices),))
        self.time_weight = checks.nonnegative(time_weight, "time_weight")
        self.effort_weight = weight
        if np.any(weight > 0) and len(self.input_indices):
            # numpy's object loops over Drake expressions leave the FPU's invalid flag set (no value is NaN)
            with np.errstate(invalid="ignore"):
                self._add_effort(weight)
        if self.time_weight > 0 and self.free_time:  # with a fixed h the time is a constant
            self.prog.AddLinearCost(self.time_weight * self.N * self.h)

    def _add_effort(self, weight):
        for Q, variables in self._effort_terms(weight):
            if self.free_time:  # h · (½ uᵀQu): the step is a variable
                self.prog.AddCost(self.h * (0.5 * variables @ Q @ variables))
            else:
                self.prog.AddQuadraticCost(self.h * Q, np.zeros(len(variables)), variables, is_convex=True)

    def add_running_cost(self, cost: Callable[[np.ndarray, np.ndarray, np.ndarray], Any]) -> list[Binding[Cost]]:
        """Adds Σ_k h · cost(g, ξ, c) over the segments, at the rule's quadrature points (the segment
        midpoint; the Galerkin rule's Gauss stages). ``cost`` maps (g (n, n), ξ (k,), c (m,)) to a scalar
        and must accept AutoDiffXd entries (numpy arithmetic does)."""
        with np.errstate(invalid="ignore"):
            return [
                self.prog.AddCost(lambda z, k=k: self._running_cost(k, z, cost), self._running_variables(k))
                for k in range(self.N)
            ]

    # ------------------------------------------------------------------ guesses, evaluation, solving
    def initial_guess(self, method: str = "quadratic") -> DiscreteTrajectory:
        """A dynamically consistent guess (Sec. 2.9.1); see `dgmc_drake.optimization.initial_guess`."""
        from dgmc_drake.optimization.initialization import initial_guess

        return initial_guess(self, method)

    def set_initial_guess(self, trajectory: DiscreteTrajectory) -> None:
        """Writes a `DiscreteTrajectory` (N segments) into the program's initial guess."""
        if trajectory.N != self.N:
            raise ValueError(f"initial guess has N = {trajectory.N} segments, the problem has N = {self.N}")
        if trajectory.force_rule != self.force_rule:
            raise ValueError(
                f"initial guess follows the {trajectory.force_rule!r} force rule, the problem {self.force_rule!r}"
            )
        self.prog.SetInitialGuess(self.xi, trajectory.xi)
        self.prog.SetInitialGuess(self.controls, trajectory.controls)
        self.prog.SetInitialGuess(self.g_variables, trajectory.g[1:].reshape(self.N, -1)[:, self._mask_index])
        if self.free_time:
            self.prog.SetInitialGuess(self.h, float(np.clip(trajectory.h, *self.h_bounds)))

    def trajectory_from(self, result: MathematicalProgramResult) -> DiscreteTrajectory:
        """The `DiscreteTrajectory` at a `MathematicalProgramResult`. Its configurations are rebuilt from
        the returned velocities by the reconstruction equation, so they are group elements to rounding
        (the lifted configuration variables satisfy it only to the solver's feasibility tolerance)."""
        h = float(result.GetSolution(self.h)) if self.free_time else self.h
        xi = result.GetSolution(self.xi)
        g = [self.start[0]]
        for step in self.maps.tau(h * xi):
            g.append(g[-1] @ step)
        return DiscreteTrajectory(np.array(g), xi, result.GetSolution(self.controls), h, self.force_rule)

    def max_constraint_violation(self, x: ArrayLike) -> float:
        """max over every constraint of the program of its bound violation at the decision-variable
        values x (e.g. ``result.get_x_val()``), evaluated here rather than taken from the solver."""
        from dgmc_drake.optimization.solvers import max_violation

        return max_violation(self.prog, x)

    def solver_options(self, solver: str = "snopt", options: Mapping[str, Any] | None = None) -> SolverOptions:
        """The pydrake `SolverOptions` that `solve` runs ``solver`` ("snopt" or "ipopt") with: our defaults
        (`SNOPT_DEFAULTS`, `IPOPT_DEFAULTS`), this problem's own (SNOPT "Hessian updates": 100 for a
        vehicle with control parameters), then ``options`` ({name: value}). `solve` adds only output
        options (its log file), so ``SnoptSolver().Solve(problem.prog, guess, problem.solver_options())``
        takes the same iterates."""
        if solver not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
        own = {}
        if solver == "snopt" and len(self.parameter_indices):
            # Control parameters (the helicopter's) leave many free directions at the optimum, which
            # SNOPT's default 10 limited-memory Hessian updates resolve slowly (docs/optimization.md).
            own["Hessian updates"] = 100
        return options_for(solver, {**own, **(options or {})})

    def guess_penetration(self) -> GuessPenetration | None:
        """The `GuessPenetration` of the program's current initial guess (its clearance constraints,
        bindings described "clearance …", negative somewhere), or None."""
        return guess_penetration(self.prog, self.prog.initial_guess())

    def solve(
        self,
        solver: str = "snopt",
        initial_guess: DiscreteTrajectory | str | None = None,
        solver_options: Mapping[str, Any] | SolverOptions | None = None,
        tolerance: float = 1e-6,
    ) -> DmocSolution:
        """Solves the program and returns a `DmocSolution`.

        Args:
            solver: "snopt" or "ipopt".
            initial_guess: a `DiscreteTrajectory`, "quadratic" or "geodesic" (the default is "quadratic";
                None keeps a guess already set with `set_initial_guess`, or the quadratic one if none).
            solver_options: {name: value} on top of `solver_options(solver)`, or a pydrake `SolverOptions`
                used as given; either way `solve` adds only its log file.
            tolerance: largest constraint violation accepted by the success re-check.

        The solution's ``h`` is the step solved at (`DmocSolution.vehicle` steps at it). If the program has
        clearance constraints and the initial guess penetrates an obstacle, `solve` warns
        (`GuessPenetrationWarning`: where, how deep, the remedies), records it as
        ``solution.guess_penetration``, and a solve that fails at an infeasible point carries the hint in its
        status; it still solves from that guess.
        """
        if solver not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
        if isinstance(initial_guess, str) or (initial_guess is None and np.all(np.isnan(self.prog.initial_guess()))):
            initial_guess = self.initial_guess(initial_guess or "quadratic")
        if initial_guess is not None:
            self.set_initial_guess(initial_guess)
        options = (
            solver_options if isinstance(solver_options, SolverOptions) else self.solver_options(solver, solver_options)
        )
        penetration = self.guess_penetration()
        if penetration is not None:
            warnings.warn(penetration.message, GuessPenetrationWarning, stacklevel=2)
        result, elapsed, iterations, violation, success, status = run_solver(self.prog, solver, options, tolerance)
        if penetration is not None and not success and violation > tolerance:  # an infeasible end, not a stall
            status += f"; {penetration.failure_note}"
        trajectory = self.trajectory_from(result)
        try:
            parameters = copy.deepcopy(self.vehicle.parameters())
        except (NotImplementedError, TypeError, AttributeError):
            parameters = None
        return DmocSolution(
            success,
            status,
            solver,
            iterations,
            elapsed,
            float(result.get_optimal_cost()),
            violation,
            trajectory,
            result,
            trajectory.h,
            penetration,
            self.vehicle,
            parameters,
            problem=self,
        )

    def resimulation_error(self, solution: DmocSolution) -> float:
        """The `DiscreteTrajectory.endpoint_error` of a solution of this problem: its controls replayed by
        the vehicle's integrator from the start, against the goal."""
        return solution.trajectory.endpoint_error(self.vehicle, self.start[1], self.goal)

    def record(self, solution: DmocSolution, program: str) -> dict[str, Any]:
        """A solution of this problem as its result-file record (docs/results.md, "The result file")."""
        trajectory = solution.trajectory
        controls = trajectory.controls
        record = {
            "program": program,
            "vehicle": self.vehicle.get_name(),
            "group": self.group.name,
            "map": self.map,
            "force_rule": self.force_rule,
            **solution.solver_fields(),
            "N": self.N,
            "time": trajectory.time,
            "configurations": trajectory.g.reshape(self.N + 1, -1),
            "velocities": trajectory.xi,
            "controls": controls[:, self.input_indices],
            "min_clearance": None,
            "parameters": self.vehicle.parameters(),
            "scene": None,
            "control_names": [self.vehicle.control_names[i] for i in self.input_indices],
        }
        if self.subspace is not None:
            record["velocity_subspace"] = self.subspace
        if len(self.parameter_indices):
            record["control_parameters"] = controls[:, self.parameter_indices]
            record["control_parameter_names"] = [self.vehicle.control_names[i] for i in self.parameter_indices]
        return record


# ---------------------------------------------------------------------- blocks of knots
class Layout:
    """The variables of one block constraint as a vector: ``keys`` are (kind, j) pairs in order, kind one
    of `DmocProblem.variables`' kinds ("g" for g_j, none for the start g_0; "xi", "c", "h" and the rule's
    own), each taken once; ``columns[(kind, j)]`` are its positions."""

    def __init__(self, problem: DmocProblem, keys: Iterable[tuple[str, int]]) -> None:
        self.columns, parts, at = {}, [], 0
        for key in keys:
            if key in self.columns or key == ("g", 0):
                continue
            variables = np.atleast_1d(problem.variables(*key))
            self.columns[key] = np.arange(at, at + len(variables))
            parts.append(variables)
            at += len(variables)
        self.variables = np.concatenate(parts)
        self.size = at
        self._indices, self._start_size = {}, len(problem._mask_index)

    def _index(self, kind, knots):
        """The positions (B, size) of one kind of variable at the knots, cached; g_0 (the start) points
        past the end of x, where `configurations` appends the start's entries."""
        key = (kind, tuple(knots))
        index = self._indices.get(key)
        if index is None:
            rows = [
                self.columns[(kind, j)] if (kind, j) != ("g", 0) else self.size + np.arange(self._start_size)
                for j in knots
            ]
            index = self._indices[key] = np.array(rows, dtype=int).reshape(len(knots), -1)
        return index

    def entries(self, problem: DmocProblem, x: np.ndarray, knots: Sequence[int]) -> np.ndarray:
        """The free entries (B, p) of g_j at the values x for the knots j (g_0: the start's)."""
        if 0 in knots:
            x = np.concatenate([x, problem.start[0].ravel()[problem._mask_index]])
        return x[self._index("g", knots)]

    def configurations(self, problem: DmocProblem, x: np.ndarray, knots: Sequence[int]) -> np.ndarray:
        """g_j (B, n, n) at the values x for the knots j (g_0 is the start)."""
        return problem.configurations(self.entries(problem, x, knots))

    def values(self, x: np.ndarray, kind: str, knots: Sequence[int]) -> np.ndarray:
        """The values (B, size) of one kind of variable at the knots j."""
        return x[self._index(kind, knots)]

    def step(self, problem: DmocProblem, x: np.ndarray) -> float:
        """h: its value in x, or the fixed step."""
        return float(x[self.columns[("h", 0)][0]]) if problem.free_time else problem.h


class Scatter:
    """Where a batch of Jacobian blocks goes: block i (r, c) to the rows ``rows[i]`` and the columns of
    variable ``keys[i]`` of a `Layout`; blocks whose key is not a variable (the start g_0) are dropped.
    ``structure`` (r, c), when given, marks the blocks' structural nonzeros (default: all)."""

    def __init__(
        self,
        layout: Layout,
        rows: Sequence[ArrayLike],
        keys: Sequence[tuple[str, int]],
        structure: np.ndarray | None = None,
    ) -> None:
        present = [i for i, key in enumerate(keys) if key in layout.columns]
        self.selection = np.array(present, dtype=int)
        self.structure = structure
        if present:
            self.rows = np.array([rows[i] for i in present], dtype=int)[:, :, None]
            self.columns = np.array([layout.columns[keys[i]] for i in present], dtype=int)[:, None, :]

    def add(self, matrix: np.ndarray, blocks: np.ndarray) -> None:
        """matrix[rows, columns] += blocks (B, r, c) (the selected ones)."""
        if len(self.selection):
            matrix[self.rows, self.columns] += blocks[self.selection]

    def mark(self, touched: np.ndarray) -> None:
        if len(self.selection):
            touched[self.rows, self.columns] |= True if self.structure is None else self.structure


class BlockConstraint:
    """One constraint over a block of knots: ``evaluate(x, jacobian)`` returns the value (rows,) and,
    with ``jacobian``, a list of (name, blocks (B, r, c)) matched by name to the ``scatters`` [(name,
    `Scatter`)] that place them. The solver sees `__call__`; `sparsity` is the union of the scatters'
    structure."""

    def __init__(
        self,
        layout: Layout,
        rows: int,
        evaluate: Callable[[np.ndarray, bool], Any],
        scatters: Iterable[tuple[str, Scatter]],
    ) -> None:
        self.layout, self.rows, self._evaluate = layout, rows, evaluate
        self.scatters = {}
        for name, scatter in scatters:
            self.scatters.setdefault(name, []).append(scatter)

    def __call__(self, x: np.ndarray, jacobian: bool) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        if not jacobian:
            return self._evaluate(x, False)
        value, parts = self._evaluate(x, True)
        matrix = np.zeros((self.rows, self.layout.size))
        for name, blocks in parts:
            for scatter in self.scatters[name]:
                scatter.add(matrix, blocks)
        return value, matrix

    @property
    def sparsity(self) -> np.ndarray:
        touched = np.zeros((self.rows, self.layout.size), dtype=bool)
        for scatters in self.scatters.values():
            for scatter in scatters:
                scatter.mark(touched)
        return touched

    def add_to(self, prog: MathematicalProgram, description: str) -> Binding[Constraint]:
        """Adds the constraint value = 0 to ``prog`` with its sparsity; returns the binding."""
        zeros = np.zeros(self.rows)
        return add_numpy_constraint(
            prog, self, self.layout.variables, zeros, zeros, sparsity=self.sparsity, description=description
        )


# ---------------------------------------------------------------------- the lifted reconstruction (2.9)
def reconstruction_terms(
    problem: DmocProblem, g: np.ndarray, xi: np.ndarray, h: float, g_next: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(g_{j+1} − g_j τ(hξ_j))[free entries] for a batch of segments, with its derivatives in g_j's free
    entries, in ξ_j and in h (the reconstruction (2.9), lifted; in g_{j+1} it is the identity): along ξ,
    τ(hξ) moves as (h dτ_{hξ} δ)^ τ(hξ) (right-trivialised)."""
    maps, mask, n = problem.maps, problem._mask_index, problem.group.n
    B = len(xi)
    T = maps.tau(h * xi)
    value = (g_next - g @ T).reshape(B, n * n)[:, mask]
    # ∂(g T)_{ac}/∂g_{eb} = δ_ae T_bc
    d_g = -np.einsum("ae,sbc->saceb", np.eye(n), T).reshape(B, n * n, n * n)[:, mask][:, :, mask]
    D = maps.d(h * xi)
    hat = problem.group.unchecked.hat
    moved = g[:, None] @ hat(np.swapaxes(D, -1, -2)) @ T[:, None]  # g (dτ e_j)^ τ, (B, j, n, n)
    d_xi = -h * np.swapaxes(moved.reshape(B, -1, n * n)[:, :, mask], 1, 2)
    d_h = -(g @ hat(np.einsum("sab,sb->sa", D, xi)) @ T).reshape(B, n * n)[:, mask]
    return value, d_g, d_xi, d_h
