"""Peer implementations for the SO(3) reorientation benchmark (a helper module, not a program).

The problem: rest-to-rest reorientation of a rigid body with inertia J (default diag(1, 2, 3)) from
R(0) = I to R(T) = R_goal, minimising the control effort ½∫|u|² dt, with N segments of h = T/N.

Peer 1, `casadi_dmoc`: the *same* discrete problem as our `DmocProblem` (τ = cay, lifted rotations,
midpoint force rule), written in CasADi and solved by IPOPT with its exact Hessian and MUMPS:

- variables per segment k = 0..N−1, interleaved: ξ_k ∈ R³, u_k ∈ R³, R_{k+1} (9 entries, row-major);
- reconstruction R_{k+1} = R_k cay(hξ_k), all 9 entries (R_0 = I is a constant);
- with A(x) = dcay⁻¹_x = I − x̂/2 + xxᵀ/4: μ⁻_k = A(hξ_k)ᵀJξ_k − (h/2)u_k and
  μ⁺_k = A(−hξ_k)ᵀJξ_k + (h/2)u_k, node equations μ⁻_0 = 0, μ⁻_k = μ⁺_{k−1} (k = 1..N−1), μ⁺_{N−1} = 0;
- terminal vee((E − Eᵀ)/2) = 0 with E = R_goalᵀR_N; cost Σ (h/2)|u_k|².

Its costs agree with `DmocProblem` + IPOPT (the tests ask 1e-6 relative). By default it starts from our
own quadratic-interpolation guess (`dmoc_guess`), so both start from the same point. It is built as SX
graphs with `nlpsol`, the fastest form measured, without ``jit``, whose compile time outweighs its gain
(the tuning: docs/cli.md, "The SO(3) peers"). J, h and R_goal are NLP parameters, so one solver is built
per N (cached in `_CASADI_SOLVERS`) and serves every goal, inertia and duration; its build time is
reported apart from the solve time. IPOPT options are CasADi's defaults (tol 1e-8, exact Hessian, MUMPS),
with output silenced.

Peer 2, `direct_collocation_quaternion`: Drake's `DirectCollocation` (Hermite–Simpson, first-order
hold input) on the continuous rigid body with a unit-quaternion state, solved by SNOPT:

- state x = (q (w, x, y, z), ω), input u; q̇ = ½ q ⊗ (0, ω), Jω̇ = (Jω) × ω + u, as a
  `SymbolicVectorSystem` (faster per solve than a Python `TemplateSystem` LeafSystem on AutoDiffXd);
- N + 1 knots at fixed h = T/N, running cost ½uᵀu (½ so the objective, the trapezoidal ∫ of ½|u|²,
  is on the same scale as our Σ (h/2)|u_k|²; the optimum is that of uᵀu);
- x(0) = (1, 0, 0, 0, 0, 0, 0), ω(N) = 0, and the 3 equations vec(q_goal* ⊗ q_N) = 0 (q_N parallel to
  the goal quaternion; either sign is the same rotation). Fixing all 4 entries q_N = q_goal instead
  is over-determined: the collocation does not keep |q| = 1 exactly, so |q_N| = 1 is an extra
  condition that changes the problem. No unit-norm constraints at the knots: the quaternion dynamics
  keep |q| = 1 to the collocation accuracy (reported as `quaternion_norm_error`);
- initial guess: slerp from identity to the goal (shortest arc, goal quaternion with w ≥ 0) with the
  smoothstep timing s(t) = 3(t/T)² − 2(t/T)³, so ω(0) = ω(T) = 0, and the inverse-dynamics torques
  u = Jω̇ − (Jω) × ω of that motion (dynamically consistent).
- success: the same criterion as `DmocSolution` (SNOPT info 1, and our own re-check that every
  constraint holds to 1e-6 at the returned point), plus the check that the decision variables moved
  away from the guess (Drake also calls info 3 a success, and a DirectCollocation solve can come
  back with the guess unchanged). SNOPT runs with Drake's defaults except a major feasibility
  tolerance of 1e-7 (`DIRCOL_SNOPT_OPTIONS`), without which it stops short of that re-check at
  N = 128.

The accuracy metric, `terminal_orientation_error`, re-simulates the *continuous* rigid body
(Ṙ = Rω̂, Jω̇ = (Jω) × ω + u(t)) from rest with solve_ivp (DOP853, rtol = atol = 1e-12) segment by
segment through the pieces of a `PiecewiseControl` (so the jumps of a zero-order hold are never
stepped over), and returns the angle of R_goalᵀR(T) and |ω(T)|. Controls: `zero_order_hold` of our
segment torques (the midpoint rule's reconstruction) and `from_drake_trajectory` of DirectCollocation's
first-order hold.

The measured comparison of the peers with our DMOC (times, iterations, costs, accuracy per N) is in
docs/cli.md, "The SO(3) peers".
"""

import os
import tempfile
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

DEFAULT_INERTIA = np.diag([1.0, 2.0, 3.0])


# ---------------------------------------------------------------------- shared helpers
def _skew(x):
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


def dcay_inv(x):
    """A(x) = dcay⁻¹_x = I − x̂/2 + xxᵀ/4, the formula the CasADi peer writes symbolically (numpy)."""
    x = np.asarray(x, dtype=float)
    return np.eye(3) - _skew(x) / 2 + np.outer(x, x) / 4


def cay(x):
    """cay(x) = I + 4/(4 + |x|²)(x̂ + x̂²/2) (numpy)."""
    x = np.asarray(x, dtype=float)
    W = _skew(x)
    return np.eye(3) + 4 / (4 + x @ x) * (W + W @ W / 2)


def _check(J, R_goal, N, T):
    J = np.asarray(J, dtype=float)
    R_goal = np.asarray(R_goal, dtype=float)
    if J.shape != (3, 3) or not np.allclose(J, J.T) or np.linalg.eigvalsh(J).min() <= 0:
        raise ValueError(f"J must be a symmetric positive definite 3×3 matrix, got {J.tolist()}")
    if R_goal.shape != (3, 3) or np.abs(R_goal.T @ R_goal - np.eye(3)).max() > 1e-9 or np.linalg.det(R_goal) <= 0:
        raise ValueError(f"R_goal must be a rotation matrix, got {R_goal.tolist()}")
    if int(N) != N or N < 3:
        raise ValueError(f"N must be an integer ≥ 3, got {N!r}")
    if not T > 0:
        raise ValueError(f"T must be positive, got {T!r}")
    return J, R_goal, int(N), float(T)


def dmoc_problem(J, R_goal, N, T=1.0, **options):
    """Our `DmocProblem` for the benchmark problem (τ = cay, rest to rest, fixed duration T); ``options``
    go to `DmocProblem` (e.g. ``force_rule="galerkin"``)."""
    from dgmc_drake.optimization import DmocProblem
    from dgmc_drake.vehicles import RigidBody

    J, R_goal, N, T = _check(J, R_goal, N, T)
    body = RigidBody(inertia=J, h=T / N, map="cay")
    return DmocProblem(body, N, start=(np.eye(3), np.zeros(3)), goal=(R_goal, np.zeros(3)), duration=T, **options)


def dmoc_guess(J, R_goal, N, T=1.0, method="quadratic"):
    """Our initial guess (`DmocProblem.initial_guess`) as {"xi": (N, 3), "u": (N, 3), "R": (N+1, 3, 3)}."""
    trajectory = dmoc_problem(J, R_goal, N, T).initial_guess(method)
    return {"xi": trajectory.xi, "u": trajectory.controls, "R": trajectory.g}


def dmoc_residuals(J, R_goal, T, xi, u, R):
    """The constraints of the discrete problem evaluated in numpy, max |·| of (reconstruction, node
    equations, terminal): an independent re-check of a solution of either implementation."""
    N = len(xi)
    h = T / N
    reconstruction = max(np.abs(R[k + 1] - R[k] @ cay(h * xi[k])).max() for k in range(N))
    leaving = np.array([dcay_inv(h * x).T @ J @ x for x in xi]) - h / 2 * u
    arriving = np.array([dcay_inv(-h * x).T @ J @ x for x in xi]) + h / 2 * u
    nodes = np.vstack([leaving[:1], leaving[1:] - arriving[:-1], arriving[-1:]])
    E = R_goal.T @ R[N]
    S = (E - E.T) / 2
    terminal = np.array([S[2, 1], S[0, 2], S[1, 0]])
    return float(reconstruction), float(np.abs(nodes).max()), float(np.abs(terminal).max())


@dataclass
class PeerSolution:
    """What the peers return. ``cost`` is the solver's objective (½∫|u|² in each method's quadrature);
    ``solve_time_s`` times the solver call only, ``build_time_s`` the construction of the problem
    (for the CasADi peer: of the cached solver for this N, whenever it was built)."""

    success: bool
    status: str
    cost: float
    iterations: int
    solve_time_s: float
    build_time_s: float
    max_constraint_violation: float
    details: dict = field(default_factory=dict, repr=False)


# ---------------------------------------------------------------------- peer 1: CasADi + IPOPT
_CASADI_SOLVERS = {}
"""(N, options) → (nlpsol function, build time): one solver per N serves every goal, J and T."""


def _casadi_skew(x):
    import casadi as ca

    return ca.vertcat(ca.horzcat(0, -x[2], x[1]), ca.horzcat(x[2], 0, -x[0]), ca.horzcat(-x[1], x[0], 0))


def casadi_cay(x):
    """cay(x) for a CasADi (3, 1) SX/MX/DM column: the map the CasADi peer's reconstruction uses."""
    import casadi as ca

    W = _casadi_skew(x)
    return ca.DM.eye(3) + 4 / (4 + ca.dot(x, x)) * (W + W @ W / 2)


def casadi_dcay_inv(x):
    """A(x) = dcay⁻¹_x = I − x̂/2 + xxᵀ/4 for a CasADi (3, 1) column: the CasADi peer's Legendre map."""
    import casadi as ca

    return ca.DM.eye(3) - _casadi_skew(x) / 2 + x @ x.T / 4


def _casadi_solver(N, ipopt_options):
    key = (N, tuple(sorted((k, repr(v)) for k, v in ipopt_options.items())))
    if key in _CASADI_SOLVERS:
        return _CASADI_SOLVERS[key], False
    import casadi as ca

    began = time.perf_counter()
    SX = ca.SX

    def matrix(entries):  # 9 row-major entries → 3×3 (CasADi reshapes column-major)
        return ca.reshape(entries, 3, 3).T

    p = SX.sym("p", 19)  # J (9, row-major), h, R_goal (9, row-major)
    J, h, R_goal = matrix(p[:9]), p[9], matrix(p[10:19])
    z = SX.sym("z", 15 * N)
    xi = [z[15 * k : 15 * k + 3] for k in range(N)]
    u = [z[15 * k + 3 : 15 * k + 6] for k in range(N)]
    R = [SX.eye(3)] + [matrix(z[15 * k + 6 : 15 * k + 15]) for k in range(N)]

    leaving = [casadi_dcay_inv(h * xi[k]).T @ (J @ xi[k]) - h / 2 * u[k] for k in range(N)]
    arriving = [casadi_dcay_inv(-h * xi[k]).T @ (J @ xi[k]) + h / 2 * u[k] for k in range(N)]
    constraints = [ca.reshape((R[k + 1] - R[k] @ casadi_cay(h * xi[k])).T, 9, 1) for k in range(N)]
    constraints.append(leaving[0])
    constraints += [leaving[k] - arriving[k - 1] for k in range(1, N)]
    constraints.append(-arriving[N - 1])
    E = R_goal.T @ R[N]
    S = (E - E.T) / 2
    constraints.append(ca.vertcat(S[2, 1], S[0, 2], S[1, 0]))
    cost = sum(h / 2 * ca.dot(u[k], u[k]) for k in range(N))

    options = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"}
    options.update({f"ipopt.{k}": v for k, v in ipopt_options.items()})
    solver = ca.nlpsol(f"so3_dmoc_{N}", "ipopt", {"x": z, "p": p, "f": cost, "g": ca.vertcat(*constraints)}, options)
    entry = (solver, time.perf_counter() - began)
    _CASADI_SOLVERS[key] = entry
    return entry, True


def casadi_dmoc(J, R_goal, N, T=1.0, guess=None, *, ipopt_options=None, tolerance=1e-6):
    """Solves the discrete DMOC problem (module docstring) with CasADi + IPOPT (exact Hessian, MUMPS).

    Args:
        J: inertia (3, 3), symmetric positive definite. R_goal: goal rotation (3, 3).
        N: segments; T: duration (h = T/N).
        guess: {"xi": (N, 3), "u": (N, 3), "R": (N+1, 3, 3)}; None uses `dmoc_guess` (ours).
        ipopt_options: extra IPOPT options (names without the "ipopt." prefix); each distinct set of
            options builds its own cached solver.
        tolerance: largest constraint violation (re-checked in numpy) accepted as success.

    Returns a `PeerSolution`; ``details`` holds xi (N, 3), u (N, 3), R (N+1, 3, 3), the IPOPT
    return status and whether this call built the solver (``built``).
    """
    J, R_goal, N, T = _check(J, R_goal, N, T)
    (solver, build_time), built = _casadi_solver(N, dict(ipopt_options or {}))
    guess = dmoc_guess(J, R_goal, N, T) if guess is None else guess
    xi0, u0, R0 = (np.asarray(guess[k], dtype=float) for k in ("xi", "u", "R"))
    if xi0.shape != (N, 3) or u0.shape != (N, 3) or R0.shape != (N + 1, 3, 3):
        raise ValueError(
            f"guess shapes must be xi (N, 3), u (N, 3), R (N+1, 3, 3) for N = {N}, got "
            f"{xi0.shape}, {u0.shape}, {R0.shape}"
        )
    z0 = np.hstack([xi0, u0, R0[1:].reshape(N, 9)]).ravel()
    parameters = np.concatenate([J.ravel(), [T / N], R_goal.ravel()])

    began = time.perf_counter()
    result = solver(x0=z0, p=parameters, lbg=0.0, ubg=0.0)
    elapsed = time.perf_counter() - began

    stats = solver.stats()
    Z = np.asarray(result["x"]).reshape(N, 15)
    xi, u = Z[:, :3], Z[:, 3:6]
    R = np.concatenate([np.eye(3)[None], Z[:, 6:].reshape(N, 3, 3)])
    violation = max(dmoc_residuals(J, R_goal, T, xi, u, R))
    status = stats["return_status"]
    success = bool(status == "Solve_Succeeded" and violation <= tolerance)
    return PeerSolution(
        success,
        f"IPOPT {status}",
        float(result["f"]),
        int(stats["iter_count"]),
        elapsed,
        build_time,
        violation,
        {"xi": xi, "u": u, "R": R, "return_status": status, "built": built},
    )


# ---------------------------------------------------------------------- peer 2: DirectCollocation
def quaternion_product(a, b):
    """a ⊗ b for quaternions (w, x, y, z); works on floats and Drake scalars."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def quaternion_rigid_body(J=DEFAULT_INERTIA):
    """The continuous rigid body as a Drake `SymbolicVectorSystem`: state (q (w, x, y, z), ω), input
    the body torque u; q̇ = ½ q ⊗ (0, ω), Jω̇ = (Jω) × ω + u. Supports double, AutoDiffXd, Expression."""
    from pydrake.symbolic import MakeVectorVariable
    from pydrake.systems.primitives import SymbolicVectorSystem

    # Scalar arithmetic only: numpy ufuncs on arrays of Expressions raise spurious "invalid value"
    # RuntimeWarnings (floating-point flags set inside Drake's Expression operations).
    J = np.asarray(J, dtype=float)
    J_inv = np.linalg.inv(J)
    x, u = MakeVectorVariable(7, "x"), MakeVectorVariable(3, "u")
    q, w = list(x[:4]), list(x[4:])

    def times(A, v):
        return [sum(A[i, j] * v[j] for j in range(3)) for i in range(3)]

    Jw = times(J, w)
    gyroscopic = [Jw[1] * w[2] - Jw[2] * w[1], Jw[2] * w[0] - Jw[0] * w[2], Jw[0] * w[1] - Jw[1] * w[0]]
    q_dot = [0.5 * c for c in quaternion_product(q, [0.0, w[0], w[1], w[2]])]
    w_dot = times(J_inv, [gyroscopic[i] + u[i] for i in range(3)])
    return SymbolicVectorSystem(state=x, input=u, dynamics=np.array(q_dot + w_dot, dtype=object))


def slerp_guess(J, R_goal, N, T=1.0):
    """(times (N+1,), states (7, N+1), inputs (3, N+1)): slerp from I to R_goal along the shortest arc
    with smoothstep timing (rest to rest) and the inverse-dynamics torques of that motion."""
    from dgmc_drake.lie import SO3

    rotation = SO3.log(R_goal)  # |rotation| ≤ π
    angle = np.linalg.norm(rotation)
    axis = rotation / angle if angle > 0 else np.array([1.0, 0.0, 0.0])
    t = np.linspace(0.0, T, N + 1)
    s, s_dot, s_ddot = 3 * (t / T) ** 2 - 2 * (t / T) ** 3, 6 * t / T**2 * (1 - t / T), 6 / T**2 * (1 - 2 * t / T)
    q = np.vstack([np.cos(s * angle / 2), np.outer(axis, np.sin(s * angle / 2))])
    omega, omega_dot = np.outer(rotation, s_dot), np.outer(rotation, s_ddot)
    u = J @ omega_dot - np.cross(J @ omega, omega, axis=0)
    return t, np.vstack([q, omega]), u


DIRCOL_SNOPT_OPTIONS = {"Major feasibility tolerance": 1e-7}
"""SNOPT scales its default 1e-6 by the size of the solution, and Drake's Hermite–Simpson defects are rates
(state per h), so at large N it stops with defects that fail our 1e-6 re-check; 1e-7 passes it at no
measurable cost (measured: docs/cli.md, "The SO(3) peers")."""


def direct_collocation_quaternion(J, R_goal, N, T=1.0, *, solver_options=None, tolerance=1e-6):
    """Drake `DirectCollocation` on the quaternion rigid body, solved by SNOPT (module docstring).

    ``solver_options`` are SNOPT options added to (and overriding) `DIRCOL_SNOPT_OPTIONS`.

    Returns a `PeerSolution`; ``details`` holds the SNOPT ``info``, ``moved`` (the solution differs from
    the guess), ``times`` (N+1,), ``states`` (N+1, 7), ``inputs`` (N+1, 3) at the knots,
    ``input_trajectory`` (`ReconstructInputTrajectory`, first-order hold), ``state_trajectory``
    (cubic Hermite), ``control`` (a `PiecewiseControl` of the input trajectory) and
    ``quaternion_norm_error`` (max ||q_k| − 1| over the knots).
    """
    from pydrake.planning import DirectCollocation
    from pydrake.solvers import CommonSolverOption, SnoptSolver, SolverOptions
    from pydrake.trajectories import PiecewisePolynomial

    from dgmc_drake.lie.so3 import rotation_to_quaternion
    from dgmc_drake.optimization.direct import max_violation, snopt_iterations, snopt_status

    J, R_goal, N, T = _check(J, R_goal, N, T)
    began = time.perf_counter()
    system = quaternion_rigid_body(J)
    dircol = DirectCollocation(
        system, system.CreateDefaultContext(), num_time_samples=N + 1, minimum_time_step=T / N, maximum_time_step=T / N
    )
    prog = dircol.prog()
    u = dircol.input()
    dircol.AddRunningCost(0.5 * sum(v * v for v in u))
    start = np.array([1.0, 0, 0, 0, 0, 0, 0])
    prog.AddBoundingBoxConstraint(start, start, dircol.initial_state())
    final = dircol.final_state()
    prog.AddBoundingBoxConstraint(np.zeros(3), np.zeros(3), final[4:])
    times, states, inputs = slerp_guess(J, R_goal, N, T)
    q_goal = rotation_to_quaternion(R_goal)
    if q_goal @ states[:4, -1] < 0:  # the sign nearest the guess (the slerp ends at w ≥ 0 already)
        q_goal = -q_goal
    # vec(q_goal* ⊗ q_N) = 0 is linear in q_N: M q_N = 0 with the columns M e_j = vec(q_goal* ⊗ e_j).
    conjugate = q_goal * np.array([1.0, -1.0, -1.0, -1.0])
    M = np.column_stack([quaternion_product(conjugate, e)[1:] for e in np.eye(4)])
    prog.AddLinearEqualityConstraint(M, np.zeros(3), final[:4])
    dircol.SetInitialTrajectory(
        PiecewisePolynomial.FirstOrderHold(times, inputs), PiecewisePolynomial.FirstOrderHold(times, states)
    )
    build_time = time.perf_counter() - began

    engine = SnoptSolver()
    options = SolverOptions()
    handle, log = tempfile.mkstemp(prefix="so3-dircol-snopt-", suffix=".log")
    os.close(handle)
    options.SetOption(CommonSolverOption.kPrintFileName, log)
    for key, value in {**DIRCOL_SNOPT_OPTIONS, **(solver_options or {})}.items():
        options.SetOption(engine.solver_id(), key, value)
    began = time.perf_counter()
    result = engine.Solve(prog, None, options)
    elapsed = time.perf_counter() - began
    try:
        with open(log, errors="replace") as stream:
            iterations = snopt_iterations(stream.read())
    finally:
        os.unlink(log)

    violation = max_violation(prog, result.get_x_val())
    moved = bool(np.abs(result.get_x_val() - prog.initial_guess()).max() > 1e-9)
    info = int(result.get_solver_details().info)
    optimal, status = snopt_status(result)
    success = bool(result.is_success() and optimal and violation <= tolerance and moved)
    if not moved:
        status += "; returned the initial guess unchanged"
    knot_times = dircol.GetSampleTimes(result)
    knot_states, knot_inputs = dircol.GetStateSamples(result).T, dircol.GetInputSamples(result).T
    input_trajectory = dircol.ReconstructInputTrajectory(result)
    details = {
        "info": info,
        "moved": moved,
        "times": knot_times,
        "states": knot_states,
        "inputs": knot_inputs,
        "input_trajectory": input_trajectory,
        "state_trajectory": dircol.ReconstructStateTrajectory(result),
        "control": from_drake_trajectory(input_trajectory),
        "quaternion_norm_error": float(np.abs(np.linalg.norm(knot_states[:, :4], axis=1) - 1).max()),
    }
    return PeerSolution(
        success, status, float(result.get_optimal_cost()), iterations, elapsed, build_time, violation, details
    )


# ---------------------------------------------------------------------- peer 3: Crocoddyl FDDP (optional)
def crocoddyl_available():
    """Whether Crocoddyl and Pinocchio import (``pip install crocoddyl``; not a dependency of the package)."""
    try:
        import crocoddyl  # noqa: F401
        import pinocchio  # noqa: F401
    except ImportError:
        return False
    return True


def crocoddyl_fddp(J, R_goal, N, T=1.0, *, terminal_weight=1e8, max_iterations=200, tolerance=1e-5):
    """The reorientation in Crocoddyl, natively (no Python callbacks): the rigid body as a Pinocchio model
    with one spherical joint (inertia J, no gravity), fully actuated; N RK4 intervals of h = T/N with the
    torque held on each; running cost ½|u|² (Crocoddyl integrates it over the interval); the goal as a
    soft terminal cost, ``terminal_weight``·½|x_N ⊖ (q_goal, 0)|² (Crocoddyl's state difference on the
    quaternion manifold); FDDP from rest with zero torques. ``success``: FDDP converged and the terminal
    state is within ``tolerance`` of the goal. ``details`` holds the torques u (N, 3). Re-simulated on the
    continuous body, its torques' terminal error is second order in h, like the midpoint rule's
    (tests/test_so3_peers.py)."""
    import crocoddyl
    import pinocchio
    from scipy.spatial.transform import Rotation

    J, R_goal, N, T = _check(J, R_goal, N, T)
    began = time.perf_counter()
    model = pinocchio.Model()
    joint = model.addJoint(0, pinocchio.JointModelSpherical(), pinocchio.SE3.Identity(), "body")
    model.appendBodyToJoint(joint, pinocchio.Inertia(1.0, np.zeros(3), J), pinocchio.SE3.Identity())
    model.gravity = pinocchio.Motion.Zero()
    state = crocoddyl.StateMultibody(model)
    actuation = crocoddyl.ActuationModelFull(state)
    goal = np.concatenate([Rotation.from_matrix(R_goal).as_quat(), np.zeros(3)])  # (x, y, z, w): Pinocchio's order

    def node(terminal):
        costs = crocoddyl.CostModelSum(state, actuation.nu)
        if terminal:
            residual = crocoddyl.ResidualModelState(state, goal, actuation.nu)
            costs.addCost("goal", crocoddyl.CostModelResidual(state, residual), terminal_weight)
        else:
            costs.addCost(
                "effort", crocoddyl.CostModelResidual(state, crocoddyl.ResidualModelControl(state, actuation.nu)), 1.0
            )
        dynamics = crocoddyl.DifferentialActionModelFreeFwdDynamics(state, actuation, costs)
        if terminal:
            return crocoddyl.IntegratedActionModelEuler(dynamics, 0.0)
        return crocoddyl.IntegratedActionModelRK(dynamics, crocoddyl.RKType.four, T / N)

    problem = crocoddyl.ShootingProblem(state.zero(), [node(False)] * N, node(True))
    solver = crocoddyl.SolverFDDP(problem)
    build = time.perf_counter() - began
    began = time.perf_counter()
    converged = solver.solve([state.zero()] * (N + 1), [np.zeros(3)] * N, max_iterations)
    elapsed = time.perf_counter() - began
    end = np.asarray(solver.xs[-1])
    miss = float(np.abs(state.diff(end, goal)).max())
    u = np.array(solver.us)
    effort = float(T / N / 2 * np.sum(u**2))
    success = bool(converged and miss <= tolerance)
    return PeerSolution(
        success,
        f"FDDP {'converged' if converged else 'stopped'} in {solver.iter} iterations, terminal miss {miss:.2g}",
        effort,
        int(solver.iter),
        elapsed,
        build,
        miss,
        {"u": u},
    )


# ---------------------------------------------------------------------- the accuracy metric
class PiecewiseControl:
    """A piecewise-polynomial torque u(t) (3,) on [breaks[0], breaks[-1]]: order 0 holds values[k] on
    [t_k, t_{k+1}) (values (M, 3)); order 1 interpolates linearly between values[k] at the breaks
    (values (M+1, 3)). `piece(k)` is segment k's polynomial on the closed segment, which is what the
    segment-by-segment integration of `terminal_orientation_error` uses."""

    def __init__(self, breaks, values, order):
        self.breaks = np.asarray(breaks, dtype=float)
        self.values = np.asarray(values, dtype=float)
        self.order = int(order)
        expected = len(self.breaks) - 1 + self.order
        if self.order not in (0, 1) or self.values.shape != (expected, 3) or np.any(np.diff(self.breaks) <= 0):
            raise ValueError(
                f"order {order} needs increasing breaks and values ({expected}, 3), got {self.values.shape}"
            )

    def piece(self, k):
        a, b = self.breaks[k], self.breaks[k + 1]
        if self.order == 0:
            value = self.values[k]
            return lambda t: value
        start, end = self.values[k], self.values[k + 1]
        return lambda t: start + (t - a) / (b - a) * (end - start)

    def __call__(self, t):
        k = int(np.clip(np.searchsorted(self.breaks, t, side="right") - 1, 0, len(self.breaks) - 2))
        return self.piece(k)(t)


def zero_order_hold(u, T=1.0):
    """Our DMOC segment torques u (N, 3) held constant on [t_k, t_{k+1}), t_k = kT/N."""
    u = np.asarray(u, dtype=float)
    return PiecewiseControl(np.linspace(0.0, T, len(u) + 1), u, 0)


def first_order_hold(times, values):
    """Linear interpolation of knot values (M+1, 3) at the times (M+1,)."""
    return PiecewiseControl(times, values, 1)


def from_drake_trajectory(trajectory):
    """A Drake `PiecewisePolynomial` of degree 0 (zero-order hold) or 1 (first-order hold, as
    `DirectCollocation.ReconstructInputTrajectory` returns) as a `PiecewiseControl`."""
    breaks = np.asarray(trajectory.get_segment_times())
    degree = max(trajectory.getSegmentPolynomialDegree(k) for k in range(trajectory.get_number_of_segments()))
    if degree > 1:
        raise ValueError(f"only zero- and first-order holds are supported, got degree {degree}")
    if degree == 0:
        return PiecewiseControl(breaks, [trajectory.value(t).ravel() for t in breaks[:-1]], 0)
    return PiecewiseControl(breaks, [trajectory.value(t).ravel() for t in breaks], 1)


def rotation_angle(R):
    """The rotation angle of R in [0, π] (atan2 of sin and cos: accurate for small angles too)."""
    S = (R - R.T) / 2
    return float(np.arctan2(np.linalg.norm([S[2, 1], S[0, 2], S[1, 0]]), (np.trace(R) - 1) / 2))


def simulate_rigid_body(J, control_function, T=1.0, rtol=1e-12, atol=1e-12):
    """(R(T), ω(T)) of the continuous rigid body from rest at R = I under ``control_function``: a
    `PiecewiseControl` (integrated piece by piece) or any callable u(t) (integrated in steps of at
    most T/1000)."""
    J = np.asarray(J, dtype=float)
    J_inv = np.linalg.inv(J)

    def rhs(t, y, u):
        R, w = y[:9].reshape(3, 3), y[9:]
        return np.concatenate([(R @ _skew(w)).ravel(), J_inv @ (np.cross(J @ w, w) + u(t))])

    y = np.concatenate([np.eye(3).ravel(), np.zeros(3)])
    if isinstance(control_function, PiecewiseControl):
        breaks = control_function.breaks
        if abs(breaks[0]) > 1e-12 or abs(breaks[-1] - T) > 1e-9 * T:
            raise ValueError(f"the control spans [{breaks[0]}, {breaks[-1]}], not [0, {T}]")
        pieces = [(breaks[k], breaks[k + 1], control_function.piece(k)) for k in range(len(breaks) - 1)]
        max_step = np.inf
    else:
        pieces, max_step = [(0.0, T, control_function)], T / 1000
    for a, b, u in pieces:
        solution = solve_ivp(rhs, (a, b), y, method="DOP853", rtol=rtol, atol=atol, max_step=max_step, args=(u,))
        if not solution.success:
            raise RuntimeError(f"solve_ivp failed on [{a}, {b}]: {solution.message}")
        y = solution.y[:, -1]
    return y[:9].reshape(3, 3), y[9:]


def terminal_orientation_error(J, R_goal, control_function, T=1.0):
    """(angle of R_goalᵀR(T) in radians, |ω(T)|) of the continuous rigid body re-simulated from rest
    at R = I under ``control_function`` (see `simulate_rigid_body`)."""
    R, w = simulate_rigid_body(J, control_function, T)
    return rotation_angle(np.asarray(R_goal, dtype=float).T @ R), float(np.linalg.norm(w))
