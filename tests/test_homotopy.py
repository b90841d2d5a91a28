"""Homotopy continuation (dgmc_drake.homotopy): the embedding method with its adaptive step, the
predictor–corrector trace through turning points and past bifurcations, the scene deformations
(checked against scipy and closed forms) and a program whose final stage meets the undeformed
constraints (checked by trimesh)."""

import numpy as np
import pytest
import scipy.ndimage
from clearance_check import clearance as trimesh_clearance

from dgmc_drake.cli import main
from dgmc_drake.geometry import SceneWorld, load_scene
from dgmc_drake.geometry.constraints import ClearanceEvaluator
from dgmc_drake.homotopy import (
    HomotopyFailure,
    StageOutcome,
    TraceFailure,
    embed,
    mountain_centre,
    shrunk,
    smooth_heights,
    smoothed,
    tangent,
    trace,
)
from dgmc_drake.results import read_result


def _reach(limit):
    """A stage solver that only converges within ``limit`` of its warm start's λ."""

    def solve(lam, warm):
        previous = 1.0 if warm is None else warm
        ok = abs(lam - previous) <= limit + 1e-12
        return StageOutcome(ok, lam if ok else None, iterations=3, status="ok" if ok else "too far")

    return solve


def test_embedding_adapts_its_step():
    chain = embed(_reach(0.1), step=0.25, grow=1.5)
    assert chain.solution == 0.0 and chain.accepted[-1].lam == 0.0
    lams = [s.lam for s in chain.accepted]
    assert np.all(np.diff(lams) < 0) and np.max(-np.diff(lams)) <= 0.1 + 1e-12
    assert any(not s.success for s in chain.stages)  # the first 0.25 step failed and was halved
    easy = embed(_reach(1.0), step=0.25, grow=2.0)
    assert [s.lam for s in easy.stages] == [1.0, 0.75, 0.25, 0.0]  # 0.25, then 0.5, then the rest


def test_embedding_fails_clearly_with_its_stages():
    with pytest.raises(HomotopyFailure, match="below 0.01") as error:
        embed(_reach(0.001), step=0.25, min_step=0.01)
    assert error.value.stages[0].success and not error.value.stages[-1].success
    with pytest.raises(HomotopyFailure, match="first stage"):
        embed(lambda lam, warm: StageOutcome(False, None, status="no"))
    with pytest.raises(ValueError, match="step"):
        embed(_reach(1.0), step=0.0)


def test_embedding_jumps_to_the_end_once_its_step_collapses_at_a_fold():
    """Stage optima exist only for λ ≥ 0.4 on the branch the chain follows; the end is reachable from
    any point of it (not from the first stage). The chain collapses near 0.4, then solves the end from
    its last accepted solution; without ``jump`` it fails there."""
    calls = []

    def solve(lam, warm):
        calls.append((lam, warm))
        ok = lam >= 0.4 or (lam == 0.0 and warm is not None and warm < 0.5)
        return StageOutcome(ok, lam if ok else None, iterations=3, status="ok" if ok else "no")

    chain = embed(solve, step=0.25, min_step=0.01)
    last = chain.stages[-1]
    assert last.kind == "jump" and last.success and last.lam == 0.0 and chain.solution == 0.0
    assert calls[-1][1] == min(s.lam for s in chain.stages[:-1] if s.success)  # the last accepted solution,
    assert 0.4 <= calls[-1][1] < 0.41  # the closest point the chain came to
    assert sum(s.kind == "jump" for s in chain.stages) == 1
    with pytest.raises(HomotopyFailure, match="below 0.01") as error:
        embed(solve, step=0.25, min_step=0.01, jump=False)
    assert all(s.kind == "solve" for s in error.value.stages)
    # an end that fails from the last solution too: one jump, then the failure
    with pytest.raises(HomotopyFailure, match="below 0.01") as error:
        embed(lambda lam, warm: StageOutcome(lam >= 0.4, lam, 3), step=0.25, min_step=0.01)
    assert [s.kind for s in error.value.stages].count("jump") == 1 and not error.value.stages[-1].success
    # no jump from a solution the end has already failed from
    with pytest.raises(HomotopyFailure) as error:
        embed(lambda lam, warm: StageOutcome(lam == 1.0, lam, 3), step=1.0, min_step=0.3)
    assert [s.kind for s in error.value.stages] == ["solve"] * 3 and error.value.stages[1].lam == 0.0


def test_embedding_tries_the_direct_solve_first_and_embeds_only_when_it_fails():
    calls = []

    def solve(lam, warm):
        calls.append((lam, warm))
        return StageOutcome(True, lam, iterations=2, status="ok")

    chain = embed(solve, direct_first=True)
    assert calls == [(0.0, None)] and [s.kind for s in chain.stages] == ["direct"] and chain.solution == 0.0

    calls.clear()
    reach = _reach(0.3)
    chain = embed(lambda lam, warm: (calls.append((lam, warm)), reach(lam, warm))[1], direct_first=True, step=0.25)
    assert calls[0] == (0.0, None) and calls[1] == (1.0, None)  # the direct solve failed: the embedding from λ = 1
    assert chain.stages[0].kind == "direct" and not chain.stages[0].success
    assert chain.solution == 0.0 and all(s.kind == "solve" for s in chain.stages[1:])


def test_embedding_keeps_a_solution_that_stays_feasible_without_solving():
    solved = []

    def solve(lam, warm):
        solved.append(lam)
        return StageOutcome(True, lam, iterations=5, status="ok")

    chain = embed(solve, step=0.25, grow=1.0, feasible=lambda lam, warm: lam >= 0.5)
    assert solved == [1.0, 0.25, 0.0]  # 0.75 and 0.5 were kept
    kept = [s for s in chain.stages if s.kind == "kept"]
    assert [s.lam for s in kept] == [0.75, 0.5] and all(s.success and s.iterations == 0 for s in kept)
    assert kept[0].solution == 1.0  # the λ = 1 solution carries over
    assert [s.lam for s in chain.accepted] == [1.0, 0.75, 0.5, 0.25, 0.0]


def test_embedding_does_not_retry_a_failed_target_from_the_same_solution():
    """λ = 1 solved, λ = 0 failed, λ = 0.5 kept: the warm solution is unchanged, so λ = 0 would fail
    again; the step halves to λ = 0.25 instead, and λ = 0 is tried again only from that new solution."""
    solved = []

    def solve(lam, warm):
        solved.append((lam, warm))
        return StageOutcome(lam != 0.0 or warm == 0.25, lam, iterations=5, status="ok")

    chain = embed(solve, step=1.0, grow=1.5, feasible=lambda lam, warm: lam == 0.5)
    assert solved == [(1.0, None), (0.0, 1.0), (0.25, 1.0), (0.0, 0.25)]
    assert [(s.lam, s.kind, s.success) for s in chain.stages] == [
        (1.0, "solve", True),
        (0.0, "solve", False),
        (0.5, "kept", True),
        (0.25, "solve", True),
        (0.0, "solve", True),
    ]


def _solved(x, success=True, status="ok", iterations=1, violation=0.0):
    """A stand-in for a DmocSolution with decision variables ``x`` (the fake programs below)."""
    from types import SimpleNamespace

    return SimpleNamespace(
        success=success,
        status=status,
        iterations=iterations,
        max_constraint_violation=violation,
        solve_time_s=0.0,
        result=SimpleNamespace(get_x_val=lambda: x),
    )


def test_continuation_starts_each_stage_from_the_secant_prediction():
    """From the third stage on, the start is the line through the last two accepted solutions, evaluated
    at the new λ (np.polyfit of degree 1 through them, an independent computation)."""
    from types import SimpleNamespace

    from dgmc_drake.homotopy import solve_by_continuation

    path = lambda lam: np.array([lam, lam**2, np.sin(lam)])
    state = {"lam": None, "x": None}
    starts = {}

    class Curve:
        prog = SimpleNamespace(SetInitialGuessForAllVariables=lambda x: state.update(x=np.array(x)))

        def solve(self, solver, initial_guess=None, solver_options=None, tolerance=1e-6):
            starts[state["lam"]] = state["x"]
            return _solved(path(state["lam"]))

    chain = solve_by_continuation(Curve(), lambda lam: state.update(lam=lam), step=0.25, grow=1.0)
    lams = [s.lam for s in chain.stages]
    assert lams == [1.0, 0.75, 0.5, 0.25, 0.0]
    assert np.array_equal(starts[0.75], path(1.0))  # one accepted solution: start from it
    for before, last, new in zip(lams, lams[1:], lams[2:]):
        line = np.polyfit([before, last], np.array([path(before), path(last)]), 1)
        assert np.allclose(starts[new], line[0] * new + line[1], atol=1e-12)
    # a step beyond SECANT_REACH times the secant's own starts from the last solution (the jump)
    from dgmc_drake.homotopy.continuation import SECANT_REACH

    class Fold(Curve):
        def solve(self, solver, initial_guess=None, solver_options=None, tolerance=1e-6):
            lam = state["lam"]
            starts[lam] = state["x"]
            return _solved(path(lam), success=lam >= 0.6 or lam == 0.0, status="ok")

    starts.clear()
    chain = solve_by_continuation(Fold(), lambda lam: state.update(lam=lam), step=0.25, min_step=0.01)
    assert chain.stages[-1].kind == "jump" and chain.stages[-1].success
    nearest = min(s.lam for s in chain.stages if s.success and s.lam > 0)
    assert nearest / (chain.accepted[-3].lam - nearest) > SECANT_REACH
    assert np.array_equal(starts[0.0], path(nearest))
    plain = {}
    starts.clear()
    solve_by_continuation(Curve(), lambda lam: state.update(lam=lam), step=0.25, grow=1.0, predictor=None)
    plain.update(starts)
    assert np.array_equal(plain[0.5], path(0.75))
    with pytest.raises(ValueError, match="predictor"):
        solve_by_continuation(Curve(), lambda lam: None, predictor="tangent")


def test_continuation_embeds_after_a_direct_optimum_the_task_refuses():
    """``accept`` judges every undeformed (λ = 0) optimum: a refused direct solve is a failed stage, so
    direct-first embeds; intermediate stages are not asked."""
    from types import SimpleNamespace

    from dgmc_drake.homotopy import solve_by_continuation

    state, asked = {"lam": None, "calls": 0}, []

    class Problem:
        prog = SimpleNamespace(SetInitialGuessForAllVariables=lambda x: None)

        def solve(self, solver, initial_guess=None, solver_options=None, tolerance=1e-6):
            state["calls"] += 1
            return _solved(np.array([state["lam"], state["calls"]], float))

    def accept(solution):
        asked.append(solution.result.get_x_val()[0])
        return solution.result.get_x_val()[1] > 1  # the first solve (the direct one) stops short

    chain = solve_by_continuation(
        Problem(), lambda lam: state.update(lam=lam), direct_first=True, step=0.5, accept=accept
    )
    first = chain.stages[0]
    assert first.kind == "direct" and not first.success and "refused by the task's check" in first.status
    assert [s.lam for s in chain.accepted] == [1.0, 0.5, 0.0] and asked == [0.0, 0.0]
    state["calls"] = 0
    direct = solve_by_continuation(Problem(), lambda lam: state.update(lam=lam), direct_first=True)
    assert [s.kind for s in direct.stages] == ["direct"] and direct.stages[0].success  # no check: kept


def test_continuation_accepts_feasible_uncertified_stages_only_before_the_last():
    """feasible_stages: an intermediate stage ending in SNOPT info 3 at a feasible point starts the next;
    infeasible ones and the last stage (λ = 0) are not accepted so."""
    from types import SimpleNamespace

    from dgmc_drake.homotopy import HomotopyFailure, solve_by_continuation

    def curve(verdicts):
        state = {"lam": None}

        class Curve:
            prog = SimpleNamespace(SetInitialGuessForAllVariables=lambda x: None)

            def solve(self, solver, initial_guess=None, solver_options=None, tolerance=1e-6):
                status, violation = verdicts.get(state["lam"], ("SNOPT info 1: optimal", 0.0))
                return _solved(np.zeros(2), status.startswith("SNOPT info 1"), status, 3, violation)

        return Curve(), lambda lam: state.update(lam=lam)

    stalled = ("SNOPT info 3: requested accuracy could not be achieved", 1e-9)
    chain = solve_by_continuation(*curve({1.0: stalled}), step=1.0, feasible_stages=True)
    assert [(s.lam, s.success) for s in chain.stages] == [(1.0, True), (0.0, True)]
    assert chain.stages[0].status.endswith("feasible: accepted as a stage")
    with pytest.raises(HomotopyFailure, match="first stage"):  # off by default
        solve_by_continuation(*curve({1.0: stalled}), step=1.0)
    with pytest.raises(HomotopyFailure, match="first stage"):  # infeasible: not a stage
        solve_by_continuation(*curve({1.0: (stalled[0], 1e-3)}), step=1.0, feasible_stages=True)
    with pytest.raises(HomotopyFailure, match="fell below"):  # the last stage must be an optimum
        solve_by_continuation(*curve({0.0: stalled}), step=1.0, min_step=0.4, feasible_stages=True)
    # nested: an uncertified stage still feasible at λ = 0 is not kept as the end; λ = 0 is solved
    program, deform = curve({1.0: stalled})
    program.prog.CheckSatisfied = lambda constraints, x, tolerance: True
    program.prog.GetAllConstraints = lambda: []
    chain = solve_by_continuation(program, deform, step=1.0, feasible_stages=True, nested=True)
    assert [(s.lam, s.kind) for s in chain.stages] == [(1.0, "solve"), (0.0, "solve")] and chain.solution.success


def _fold(x, lam):
    """x³ − 3x = 8(λ − ½): λ(x) has a minimum 0.25 at x = 1 and a maximum 0.75 at x = −1. Refuses λ
    outside [0, 1], as the scene deformations do."""
    if not 0 <= lam <= 1:
        raise ValueError(f"lambda {lam} outside [0, 1]")
    return np.array([x[0] ** 3 - 3 * x[0] - 8 * (lam - 0.5)])


def _fold_jacobian(x, lam):
    return np.array([[3 * x[0] ** 2 - 3, -8.0]])


class _StallingProblem:
    """A stand-in for a DMOC problem: at λ < 0.5 the solver stalls with SNOPT info 3 (feasible, short of
    its optimality tolerance) unless the optimality tolerance is looser; ``violation`` sets the stalled
    point's constraint violation. It records every solve's options and start."""

    def __init__(self, violation=0.0):
        from types import SimpleNamespace

        self.violation, self.lam, self.calls, self.start = violation, 1.0, [], None
        self.prog = SimpleNamespace(SetInitialGuessForAllVariables=lambda x: setattr(self, "start", np.array(x)))

    def solve(self, solver, initial_guess=None, solver_options=None, tolerance=1e-6):
        from types import SimpleNamespace

        from dgmc_drake.optimization.direct import DmocSolution

        options = dict(solver_options or {})
        self.calls.append((self.lam, options, None if self.start is None else self.start.copy()))
        loose = options.get("Major optimality tolerance", 1e-6) >= 1e-5
        success = self.lam >= 0.5 or loose
        status = (
            "SNOPT info 1: optimality conditions satisfied"
            if success
            else "SNOPT info 3: requested accuracy could not be achieved"
        )
        x = np.array([self.lam, len(self.calls)], float)
        violation = 0.0 if success else self.violation
        return DmocSolution(
            success, status, solver, 10, 1.0, 0.0, violation, None, SimpleNamespace(get_x_val=lambda: x)
        )


def test_continuation_polishes_a_stage_that_stalls_short_of_its_optimality_tolerance():
    from dgmc_drake.homotopy import solve_by_continuation

    problem = _StallingProblem()

    def deform(lam):
        problem.lam = lam

    # without polish_options the stalled stages fail and the chain cannot pass λ = 0.5
    with pytest.raises(HomotopyFailure):
        solve_by_continuation(problem, deform, initial_guess="guess", step=0.5, min_step=0.2)
    problem = _StallingProblem()
    chain = solve_by_continuation(
        problem,
        deform,
        initial_guess="guess",
        step=0.5,
        min_step=0.2,
        solver_options={"Major feasibility tolerance": 1e-9},
        polish_options={"Major optimality tolerance": 1e-5},
    )
    assert [s.lam for s in chain.accepted] == [1.0, 0.5, 0.0]
    last = chain.stages[-1]
    assert last.success and last.iterations == 20 and "polished" in last.status and "SNOPT info 3" in last.status
    # the polish starts from the stalled point, with the stage's options updated by the polish options
    (lam_a, options_a, _), (lam_b, options_b, start_b) = problem.calls[-2:]
    assert lam_a == lam_b == 0.0 and options_a == {"Major feasibility tolerance": 1e-9}
    assert options_b == {"Major feasibility tolerance": 1e-9, "Major optimality tolerance": 1e-5}
    np.testing.assert_array_equal(start_b, [0.0, len(problem.calls) - 1])
    # a stalled point that fails the feasibility re-check is not polished
    problem = _StallingProblem(violation=1e-3)
    with pytest.raises(HomotopyFailure) as failure:
        solve_by_continuation(
            problem,
            deform,
            initial_guess="guess",
            step=0.5,
            min_step=0.2,
            polish_options={"Major optimality tolerance": 1e-5},
        )
    assert [s.lam for s in failure.value.stages if s.success] == [1.0, 0.5]
    assert all(options == {} for _, options, _ in problem.calls)


def test_predictor_corrector_passes_turning_points_the_embedding_cannot():
    start = np.roots([1, 0, -3, -4])
    start = start[np.abs(start.imag) < 1e-12].real
    result = trace(_fold, start, jacobian=_fold_jacobian, step=0.05)
    root = np.roots([1, 0, -3, 4])
    root = root[np.abs(root.imag) < 1e-12].real
    assert np.allclose(result.x, root, atol=1e-10)
    turning = sorted((float(p.x[0]), p.lam) for p in result.turning_points)
    assert len(turning) == 2  # located to within the step's linearisation
    assert abs(turning[0][0] + 1) < 0.1 and abs(turning[0][1] - 0.75) < 0.03
    assert abs(turning[1][0] - 1) < 0.1 and abs(turning[1][1] - 0.25) < 0.03
    assert not result.bifurcations

    # the embedding method stalls at the first fold (λ = 0.25)
    def newton(lam, warm):
        x = start.copy() if warm is None else warm.copy()
        for _ in range(30):
            x = x - _fold(x, lam) / _fold_jacobian(x, lam)[0, 0]
        ok = abs(_fold(x, lam)[0]) < 1e-10 and abs(x[0] - (start if warm is None else warm)[0]) < 0.5
        return StageOutcome(bool(ok), x, 30)

    with pytest.raises(HomotopyFailure) as error:
        embed(newton, step=0.05, min_step=1e-4)
    assert 0.24 < min(s.lam for s in error.value.stages if s.success) < 0.3


def test_predictor_corrector_reports_a_bifurcation():
    """x² = (λ − ½)²: two lines crossing at (0, ½), where DH vanishes."""
    result = trace(lambda x, lam: np.array([x[0] ** 2 - (lam - 0.5) ** 2]), [0.5], step=0.1)
    assert np.allclose(result.x, [-0.5]) and len(result.bifurcations) == 1
    assert abs(result.bifurcations[0].lam - 0.5) < 0.1 and abs(result.bifurcations[0].x[0]) < 0.1


def test_tangent_spans_the_null_space():
    rng = np.random.default_rng(0)
    DH = rng.normal(size=(4, 5))
    t = tangent(DH)
    assert abs(np.linalg.norm(t) - 1) < 1e-12 and np.abs(DH @ t).max() < 1e-12
    null = np.linalg.svd(DH)[2][-1]
    assert abs(abs(null @ t) - 1) < 1e-12


def test_trace_refuses_a_start_off_the_curve_and_bad_arguments():
    with pytest.raises(TraceFailure, match="does not solve"):
        trace(lambda x, lam: np.array([x[0] ** 2 + 1.0]), [0.0])
    with pytest.raises(ValueError, match="step"):
        trace(_fold, [2.2], step=0.0)
    with pytest.raises(ValueError, match="different"):
        trace(_fold, [2.2], start=1.0, end=1.0)
    with pytest.raises(ValueError, match="1 values"):
        trace(lambda x, lam: np.zeros(2), [2.2])
    with pytest.raises(ValueError, match="end"):
        embed(_reach(1.0), end=float("nan"))


def test_trace_with_differences_stays_inside_lambda_range():
    start = np.roots([1, 0, -3, -4])
    start = start[np.abs(start.imag) < 1e-12].real
    result = trace(_fold, start, step=0.05)  # no Jacobian: central differences, one-sided at the ends
    assert abs(_fold(result.x, 0.0)[0]) < 1e-9 and len(result.turning_points) == 2


def test_smoothing_is_the_gaussian_filter_of_5_3():
    rng = np.random.default_rng(1)
    Z = rng.normal(size=(30, 20))
    for width in (0.5, 0.625, 1.3, 3.0):  # 0.625 m: 2σ/Δ = 2.5, a tie
        ours = smooth_heights(Z, 0.5, width)
        # scipy's separable filter with radius round(2σ/Δ) (truncate = 2) and replicated edges
        theirs = scipy.ndimage.gaussian_filter(Z, width / 0.5, mode="nearest", truncate=2.0)
        assert np.abs(ours - theirs).max() < 1e-12
    assert np.array_equal(smooth_heights(Z, 0.5, 0.0), Z)
    canyon = load_scene("canyon")
    for lam in (0.0, 0.5, 1.0):
        heights = smoothed(canyon, lam, sigma=6.0).obstacle("terrain").shape.params["heights"]
        assert (heights.max() < canyon.obstacle("terrain").shape.params["heights"].max()) == (lam > 0)
    with pytest.raises(ValueError, match="lambda"):
        smoothed(canyon, 1.5, 6.0)


def test_shrinking_scales_obstacles_about_their_centroids():
    tunnel = load_scene("tunnel")
    small = shrunk(tunnel, 0.75, names=["triangle", "disk_2"])
    triangle, before = (
        small.obstacle("triangle").shape.params["vertices"],
        tunnel.obstacle("triangle").shape.params["vertices"],
    )
    centre = before.mean(axis=0)  # a triangle's area centroid is its vertex mean
    assert np.allclose(triangle, centre + 0.25 * (before - centre))
    disk = small.obstacle("disk_2").shape  # a sphere on the plane: its radius shrinks, its centre stays
    assert disk.params["radius"] == pytest.approx(0.25 * 0.4) and np.array_equal(
        disk.position, tunnel.obstacle("disk_2").shape.position
    )
    assert small.obstacle("wall_south") == tunnel.obstacle("wall_south")
    assert np.ptp(shrunk(tunnel, 1.0).obstacle("quad").shape.params["vertices"], axis=0).max() < 0.02
    # λ = 0 is the scene to the last bit, so that a chain's last stage (and direct_first) solves the user's
    # problem itself: centre + 1·(P − centre) is not P in floating point, and SNOPT's path can differ by it
    centre = before.mean(axis=0)
    assert not np.array_equal(centre + 1.0 * (before - centre), before)
    assert shrunk(tunnel, 0.0) is tunnel
    with pytest.raises(ValueError, match="no obstacle named"):
        shrunk(tunnel, 0.5, names=["tree"])
    centre = mountain_centre(load_scene("canyon"))
    assert np.allclose(centre[:2], [30.0, 0.0]) and 10 < centre[2] < 12


def test_distance_blend_and_its_gradient():
    """ρ^λ = λ|p − q₁| + (1 − λ)ρ: at λ = 1 the distance to q₁, and its gradient by differences."""
    tunnel = load_scene("tunnel")
    world = SceneWorld(tunnel)
    from dgmc_drake.geometry import add_clearance_constraints
    from dgmc_drake.optimization import DiscreteUpdateProblem
    from dgmc_drake.vehicles import Car

    car = Car(h=0.25)
    problem = DiscreteUpdateProblem(car, 4, car.initial_state(), np.eye(3))
    constraints = add_clearance_constraints(problem, world, 0.1, 3.0)
    q = np.array([2.8, 0.25, 0.1])
    g = np.eye(3)
    g[:2, 2] = [2.0, -0.5]
    evaluator = constraints.evaluators[0]
    plain = evaluator.evaluate(g.ravel())[0]
    constraints.set_blend(1.0, {"disk_1": q})
    values, _ = evaluator.evaluate(g.ravel())
    assert values[2] == pytest.approx(np.linalg.norm([2.0 - 2.8, -0.5 - 0.25]), abs=1e-12)
    assert np.allclose(np.delete(values, 2), np.delete(plain, 2))
    constraints.set_blend(0.4, {"disk_1": q})
    z = g.ravel() + 1e-3 * np.random.default_rng(2).normal(size=9) * np.array([1, 1, 0, 1, 1, 0, 0, 0, 0])
    values, J = evaluator.evaluate(z)
    fd = np.array(
        [(evaluator.evaluate(z + 1e-6 * e)[0] - evaluator.evaluate(z - 1e-6 * e)[0]) / 2e-6 for e in np.eye(9)]
    ).T
    assert np.abs(J - fd).max() < 1e-4
    constraints.set_blend(0.0, {})
    assert np.allclose(evaluator.evaluate(g.ravel())[0], plain)
    with pytest.raises(ValueError, match="no colliding obstacle"):
        constraints.set_blend(0.5, {"tree": q})
    assert isinstance(evaluator, ClearanceEvaluator)


def test_car_tunnel_homotopy_ends_on_the_undeformed_tunnel(tmp_path):
    """The chain at the knots (--between-knots 0, a third of the default's time; the car's path guarantee is
    tested in tests/test_programs_scenes.py) ends on the undeformed tunnel, its knots clear by trimesh."""
    out = tmp_path / "tunnel.json"
    assert main(["run", "car-tunnel", "--homotopy", "--between-knots", "0", "--out", str(out)]) == 0
    record = read_result(out)
    assert record["success"], record["status"]
    stages = record["homotopy"]
    assert stages[0]["lambda"] == 1.0 and stages[-1]["lambda"] == 0.0 and stages[-1]["success"]
    assert all(np.diff([s["lambda"] for s in stages if s["success"]]) < 0)
    scene = load_scene("tunnel")
    g = np.array(record["configurations"]).reshape(-1, 3, 3)
    independent = trimesh_clearance(scene, scene.vehicle_geometry, g, spacing=0.05)
    assert record["min_clearance"] >= 0.1 - 1e-6 and independent >= 0.1 - 1e-6


def test_canyon_homotopy_last_stage_restores_the_terrain():
    """`helicopter-canyon --homotopy`'s stored chain (tutorials/data/canyon_homotopy.json, written by
    `python -m dgmc_drake.tutorials.make_data canyon_homotopy`) ends on the undeformed terrain. Its last
    step is re-solved here from the stage before it: λ = 0, the program's stage options and polish, from
    that stage's trajectory. It must succeed at the stored optimum; the flight re-simulated by the
    helicopter's integrator reaches the goal hover, and trimesh (no SceneGraph) confirms the clearance."""
    from dgmc_drake.geometry import add_clearance_constraints
    from dgmc_drake.geometry.constraints import segment_configurations
    from dgmc_drake.homotopy import solve_by_continuation
    from dgmc_drake.optimization.trajectory import DiscreteTrajectory
    from dgmc_drake.programs import helicopter_canyon
    from dgmc_drake.tutorials.make_data import CANYON_HOMOTOPY

    record = read_result(CANYON_HOMOTOPY)
    assert record["success"] and record["homotopy"][0]["lambda"] == 1.0
    accepted = [s for s in record["homotopy"] if s["success"]]
    assert accepted[-1]["lambda"] == 0.0 and all(np.diff([s["lambda"] for s in accepted]) < 0)
    before = accepted[-2]
    scene = load_scene("canyon")
    world = SceneWorld(scene)
    problem = helicopter_canyon.make_problem(scene, record["N"], record["duration_bounds"], record["max_rate"])
    constraints = add_clearance_constraints(
        problem,
        world,
        record["safety_distance"],
        record["influence_distance"],
        between_knots=record["between_knots"] or None,
    )
    guess = DiscreteTrajectory(
        np.array(before["configurations"]), np.array(before["velocities"]), np.array(before["controls"]), before["h"]
    )
    assert world.min_clearance(guess.g) < record["safety_distance"]  # the stage before is not yet feasible
    chain = solve_by_continuation(
        problem,
        lambda lam: constraints.set_blend(lam, {}),
        "snopt",
        initial_guess=guess,
        solver_options=helicopter_canyon.HOMOTOPY_OPTIONS["snopt"],
        polish_options=helicopter_canyon.HOMOTOPY_POLISH["snopt"],
        start=0.0,
        end=0.0,
    )
    solution = chain.solution
    assert solution.success, solution.status
    assert abs(solution.cost - record["cost"]) < 1e-3 * record["cost"]
    assert problem.resimulation_error(solution) <= helicopter_canyon.GOAL_TOLERANCE
    independent = trimesh_clearance(scene, world.vehicle_geometry, solution.trajectory.g, spacing=0.05)
    assert world.min_clearance(solution.trajectory.g) >= record["safety_distance"] - 1e-6
    trajectory = solution.trajectory
    path = segment_configurations(problem.maps, trajectory.g, trajectory.xi, trajectory.h, 20).reshape(-1, 4, 4)
    assert world.min_clearance(path) >= record["safety_distance"] - 1e-6  # between the knots too
    assert independent >= record["safety_distance"] - 1e-6  # sampled surfaces: an upper bound on the distance


@pytest.mark.parametrize("solver", ["snopt", "ipopt"])
def test_unicycle_homotopy_reaches_the_sidestep(tmp_path, solver):
    """Both solvers follow the chain from the holonomic vehicle to the unicycle; the unicycle's own replay
    of the returned velocities reaches the goal, turning on the way (a sidestep cannot be made straight)."""
    out = tmp_path / "unicycle.json"
    assert main(["run", "unicycle-homotopy", "--solver", solver, "--out", str(out)]) == 0
    record = read_result(out)
    assert record["success"] and record["resimulation_error"] < 1e-6
    g = np.array(record["configurations"]).reshape(-1, 3, 3)
    assert np.abs(g[-1] - np.array([[1, 0, 0], [0, 1, 1], [0, 0, 1.0]])).max() < 1e-6
    headings = np.arctan2(g[:, 1, 0], g[:, 0, 0])
    assert np.abs(headings).max() > 0.3
    lams = [s["lambda"] for s in record["homotopy"] if s["success"]]
    assert lams[0] == 1.0 and lams[-1] == 0.0
    holonomic = np.array(record["holonomic_configurations"]).reshape(-1, 3, 3)
    assert np.abs(np.arctan2(holonomic[:, 1, 0], holonomic[:, 0, 0])).max() < np.abs(headings).max()


def test_quadruped_inverse_kinematics_round_trip():
    from dgmc_drake.vehicles.quadruped import Quadruped

    robot = Quadruped()
    rng = np.random.default_rng(4)
    for _ in range(50):
        body = np.array([*rng.uniform(-1, 1, 2), rng.uniform(0.1, 0.2), rng.uniform(-np.pi, np.pi)])
        leg = int(rng.integers(4))
        angles = (rng.uniform(-0.4, 0.4), rng.uniform(-0.6, 0.6), rng.uniform(0.3, 2.0))
        foot = robot.forward(body, leg, angles)
        if (
            np.linalg.norm(foot - robot.hips(body)[leg]) > robot.r_max
            or foot[2] > robot.hips(body)[leg][2] - robot.r_min
        ):
            continue
        assert np.allclose(robot.leg_angles(body, foot, leg), angles, atol=1e-9)
    with pytest.raises(ValueError, match="reach"):
        robot.leg_angles(np.zeros(4), [1.0, 0.0, -0.1], 0)


def test_quadruped_start_stance_stands_on_each_stages_ground():
    """The start feet keep their x–y and follow the deformed terrain's height, so a smoothed stage does not
    start on the original rocks."""
    from dgmc_drake.geometry import heightmap_height
    from dgmc_drake.programs import quadruped_terrain
    from dgmc_drake.vehicles.quadruped import Quadruped

    scene = load_scene("rough-terrain")
    original = scene.obstacle("terrain").shape.params
    flat = smoothed(scene, 1.0, 0.3).obstacle("terrain").shape.params
    robot = Quadruped()
    body = np.array([0.9, 0.0, float(heightmap_height(original, 0.9, 0.0)) + 0.11, 0.0])
    feet = robot.nominal_feet(body, 0.11)
    terrain = quadruped_terrain.Terrain(original)
    program = quadruped_terrain.QuadrupedProgram(robot, 4, body, feet, (1.0, 0.0), 0.01, terrain)
    prog, stance = program.prog, program.stance
    ids = {v.get_id() for v in stance.ravel()}
    boxes = [b for b in prog.bounding_box_constraints() if {v.get_id() for v in b.variables()} <= ids]
    assert len(boxes) == 4
    for params, other in ((original, flat), (flat, original)):
        terrain.params = params
        for ground, holds in ((params, True), (other, False)):
            x = prog.GetInitialGuess(prog.decision_variables())
            on = feet.copy()
            on[:, 2] = heightmap_height(ground, feet[:, 0], feet[:, 1])
            prog.SetDecisionVariableValueInVector(stance, on, x)
            assert prog.CheckSatisfied(program.terrain_bindings[:4], x, 1e-9) == holds
            assert prog.CheckSatisfied(boxes, x, 1e-12)
            on[0, 0] += 0.01  # the stance's x–y is fixed
            prog.SetDecisionVariableValueInVector(stance, on, x)
            assert not prog.CheckSatisfied(boxes, x, 1e-12)


def test_a_start_stance_no_body_can_stand_on_is_refused(tmp_path, capsys):
    """The feet's height spread beyond r_max − r_min: checked against the legs' inverse kinematics over a
    grid of body poses (none reaches all four feet), and refused by the program with exit 2."""
    from dgmc_drake.programs import quadruped_terrain
    from dgmc_drake.vehicles.quadruped import Quadruped

    robot = Quadruped()
    heights = np.zeros((40, 20))
    params = {"heights": heights, "resolution": 0.05, "origin": np.array([0.0, -0.5]), "base": -1.0}
    start = np.array([1.0, 0.0])
    _, feet = quadruped_terrain.start_stance(robot, params, start)
    assert quadruped_terrain.stance_reachable(robot, feet)
    rocky = heights.copy()
    rocky[22:, 10:] = robot.r_max - robot.r_min + 0.01  # a block under the front left foot only
    params["heights"] = rocky
    _, feet = quadruped_terrain.start_stance(robot, params, start)
    assert np.ptp(feet[:, 2]) > robot.r_max - robot.r_min and not quadruped_terrain.stance_reachable(robot, feet)

    def stands(body):
        try:
            for i in range(4):
                robot.leg_angles(body, feet[i], i)
        except ValueError:
            return False
        return True

    poses = [
        (start[0] + dx, start[1] + dy, z, psi)
        for dx in (-0.05, 0.0, 0.05)
        for dy in (-0.05, 0.0, 0.05)
        for z in np.linspace(0.0, 0.4, 81)
        for psi in np.linspace(-0.6, 0.6, 7)
    ]
    assert not any(stands(b) for b in poses)
    params["heights"] = heights
    _, feet = quadruped_terrain.start_stance(robot, params, start)
    assert any(stands(b) for b in poses)  # the flat ground's stance passes the same search

    scene = tmp_path / "block.yaml"
    rows = ", ".join("[" + ", ".join(f"{v:g}" for v in row) + "]" for row in rocky)
    scene.write_text(
        f"obstacles: [{{name: terrain, type: heightmap, resolution: 0.05, origin: [0, -0.5], heights: [{rows}]}}]\n"
    )
    code = main(["run", "quadruped-terrain", "--scene", str(scene), "--start", "1", "0", "--goal", "1.3", "0"])
    assert code == 2 and "--start [1.0, 0.0]: the start stance's feet span" in capsys.readouterr().err


def _triangle_margin(point, a, b, c):
    """Inradius-style margin from the point to the triangle's edges (positive inside), orientation-free."""
    area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    margins = []
    for p, q in ((a, b), (b, c), (c, a)):
        cross = (q[0] - p[0]) * (point[1] - p[1]) - (q[1] - p[1]) * (point[0] - p[0])
        margins.append(np.sign(area) * cross / np.hypot(q[0] - p[0], q[1] - p[1]))
    return min(margins)


def test_quadruped_crosses_the_rough_terrain_by_homotopy(tmp_path):
    """Every pose statically stable with the margin, feet on the original heightmap, three feet fixed
    per step, reachable; the body ends at the goal. Checked here from the poses alone."""
    from dgmc_drake.geometry import heightmap_height
    from dgmc_drake.vehicles.quadruped import CRAWL, Quadruped

    out = tmp_path / "quadruped.json"
    assert main(["run", "quadruped-terrain", "--out", str(out)]) == 0
    record = read_result(out)
    assert record["success"], record["status"]
    params = load_scene("rough-terrain").obstacle("terrain").shape.params
    bodies, feet = np.array(record["configurations"]), np.array(record["feet"])
    robot = Quadruped()
    for k in range(len(bodies)):
        for f in feet[k]:
            assert abs(heightmap_height(params, f[0], f[1]) - f[2]) < 1e-6
        swing = CRAWL[k % 4]
        stance = [feet[k][i][:2] for i in range(4) if i != swing]
        assert _triangle_margin(bodies[k][:2], *stance) >= 0.01 - 1e-6
        for i in range(4):
            robot.leg_angles(bodies[k], feet[k][i], i)
        if k + 1 < len(bodies):
            moved = [i for i in range(4) if not np.allclose(feet[k + 1][i], feet[k][i])]
            assert set(moved) <= {swing}
    assert np.linalg.norm(bodies[-1][:2] - np.array([1.9, 0.0])) < 0.01
    assert record["homotopy"][0]["lambda"] == 1.0 and record["homotopy"][-1]["lambda"] == 0.0
    assert record["direct"]["iterations"] > 0 and "SNOPT" in record["direct"]["status"]


def test_homotopy_benchmark_quick(tmp_path, capsys):
    out = tmp_path / "bench.json"
    quick = ["bench", "homotopy", "--quick", "--families", "tunnel", "terrain"]  # rough: minutes per instance
    assert main([*quick, "--out", str(out), "--plots", str(tmp_path)]) == 0
    import json

    from png_check import assert_plot_png

    assert_plot_png(tmp_path / "homotopy_bench.png")

    table = json.loads(out.read_text())
    assert set(table["families"]) == {"tunnel", "terrain"}
    for family in table["families"].values():
        instances = family["instances"]
        assert len(instances["direct"]) == len(instances["continuation"]) == len(instances["direct-first"]) == 1
        assert 0 <= family["direct"]["success_rate"] <= 1
        direct, first = instances["direct"][0], instances["direct-first"][0]
        if direct["success"]:  # the direct-first chain is the direct solve, run afresh: the same optimum
            assert first["success"] and first["status"].endswith("(direct 0+%d)" % direct["iterations"])
            assert first["cost"] == pytest.approx(direct["cost"], rel=1e-9)
        assert family["direct-first"]["only_direct"] == 0
        assert len(family["difficulty"]) == 1
    assert table["families"]["tunnel"]["difficulty"][0]["guess_penetration_m"] > 0  # the straight guess hits
    assert "| terrain | direct-first |" in capsys.readouterr().out
    # in worker processes: the same solves, step for step
    pooled = tmp_path / "pooled.json"
    assert main(["bench", "homotopy", "--quick", "--families", "terrain", "--workers", "2", "--out", str(pooled)]) == 0
    again = json.loads(pooled.read_text())["families"]["terrain"]
    for method, rows in again["instances"].items():
        here = table["families"]["terrain"]["instances"][method][0]
        assert (rows[0]["iterations"], rows[0]["status"]) == (here["iterations"], here["status"])
        assert rows[0]["cost"] == pytest.approx(here["cost"], rel=1e-12)
    assert again["difficulty"] == table["families"]["terrain"]["difficulty"]


def test_continuation_warns_of_a_penetrating_guess_only_at_its_first_stage():
    """Each later stage starts from the last optimum, which meets the grown obstacles by design: only the
    user's own guess (the first stage) may raise `GuessPenetrationWarning`."""
    import warnings
    from types import SimpleNamespace

    from dgmc_drake.homotopy import solve_by_continuation
    from dgmc_drake.optimization import GuessPenetrationWarning

    calls = []

    class Stub:
        prog = SimpleNamespace(SetInitialGuessForAllVariables=lambda x: None)

        def solve(self, solver, initial_guess=None, solver_options=None, tolerance=1e-6):
            calls.append(initial_guess)
            warnings.warn("the initial guess penetrates obstacles", GuessPenetrationWarning, stacklevel=2)
            return _solved(np.zeros(1))

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        chain = solve_by_continuation(Stub(), lambda lam: None, initial_guess="guess", step=0.5)
    assert len(calls) >= 3 and calls[0] == "guess"
    assert sum(issubclass(w.category, GuessPenetrationWarning) for w in caught) == 1
    assert chain.stages[-1].lam == 0.0


def test_a_stage_record_is_its_result_file_entry():
    from dgmc_drake.homotopy.embedding import Stage

    stage = Stage(0.5, True, 12, 0.25, "solved", solution=object())
    assert stage.record() == {
        "lambda": 0.5,
        "success": True,
        "iterations": 12,
        "solve_time_s": 0.25,
        "status": "solved",
        "kind": "solve",
    }


def test_canyon_smoothing_keeps_the_mountain_over_the_straight_guess(capsys):
    """`helicopter_canyon.SMOOTHING`: the Gaussian filter keeps the terrain's local mean, so the straight
    guess stays inside the smoothed mountain for every σ; about 10 m brings it closest. And
    --smooth-terrain without --homotopy is refused in one line, exit 2."""
    from dgmc_drake.programs import helicopter_canyon

    canyon = load_scene("canyon")
    guess = helicopter_canyon.make_problem(canyon, 30, (4.0, 20.0), 1.0).initial_guess()
    depth = {s: SceneWorld(smoothed(canyon, 1.0, s)).min_clearance(guess.g, guess.time) for s in (4.0, 10.0, 20.0)}
    assert all(d < 0 for d in depth.values())
    assert depth[helicopter_canyon.SMOOTHING] == max(depth.values()) and -1.2 < depth[10.0] < -0.9
    assert main(["run", "helicopter-canyon", "--smooth-terrain", "10"]) == 2
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert "--smooth-terrain 10" in error and "--homotopy" in error


def test_rough_family_is_the_terrain_family_four_times_as_rough_on_a_smooth_surface_and_feasible():
    """Instance k of a terrain family is the k-th generator seed whose start stance a level body can
    reach: the rough family skips the seeds that are not (seeds 1, 2, 4 at roughness 4), the gentle
    family none."""
    from dgmc_drake.geometry.terrain import rough_terrain_heights
    from dgmc_drake.programs.homotopy import FAMILIES, ROUGH, random_terrain, terrain_difficulty

    make_rough, make_terrain = FAMILIES["rough"][0], FAMILIES["terrain"][0]
    (rough_scene, rough_seed), (gentle_scene, gentle_seed) = make_rough(1), make_terrain(1)
    rough, gentle = (scene.obstacle("terrain").shape.params for scene in (rough_scene, gentle_scene))
    assert ROUGH == 4.0 and (rough_seed, gentle_seed) == (3, 1) and make_rough(2)[1] == 5
    assert np.array_equal(rough["heights"], rough_terrain_heights(3, 4.0))
    skipped = [terrain_difficulty(random_terrain(seed, ROUGH, "cubic")) for seed in (1, 2, 4)]
    assert not any(d["start_reachable"] for d in skipped)
    assert all(d["start_feet_spread_m"] > 0.13 for d in skipped)
    assert terrain_difficulty(rough_scene)["start_reachable"]
    assert np.ptp(rough["heights"]) > 3.9 * np.ptp(rough_terrain_heights(3, 1.0))
    assert rough["surface"] == "cubic" and gentle["surface"] == "linear"
    assert rough["base"] < rough["heights"].min()


def test_homotopy_bench_iteration_limit_binds_every_solve():
    """``--iteration-limit``: the solver's own limit for each solve (SNOPT info 32 when it binds)."""
    from dgmc_drake.programs.homotopy import iteration_options, solve_instance

    assert iteration_options("snopt", None) is None
    assert iteration_options("ipopt", 7) == {"max_iter": 7}
    item = {"family": "terrain", "seed": 1, "solver": "snopt", "methods": ("direct",), "iteration_limit": 5}
    row = solve_instance(item)["rows"]["direct"]
    assert not row["success"] and row["iterations"] == 5 and "info 32" in row["status"]
