"""A roadmap path handed to DMOC as its initial guess and refined (the suggestion of thesis Sec. 2.10.2).

The best `Plan` of a roadmap is dynamically consistent but made of canned pieces (stops, turns on the
spot, coasting). `refine_plan` poses the direct DMOC problem between the plan's first and last states
(`DmocProblem`, τ = the vehicle's map, midpoint rule) at N segments with a free final time in
``duration`` × the plan's, the vehicle's bounds, clearance constraints from the same SceneGraph world along
the whole path (``between_knots`` samples per segment, `add_clearance_constraints`; None: at the knots), and
the library's cost Σ h(|u|² + w_t); its initial guess is the plan itself, sampled at N + 1 knots (the
configurations and node velocities there, the controls averaged over each block). SNOPT or IPOPT then
shapes it. Lie-group vehicles only (the helicopter, the point mass).
"""

from dataclasses import dataclass

import numpy as np

from dgmc_drake.optimization.trajectory import DiscreteTrajectory
from dgmc_drake.vehicles import LieGroupVehicle

__all__ = ["Refinement", "plan_guess", "refine_plan"]


@dataclass
class Refinement:
    """What `refine_plan` returns: the DMOC ``solution`` (a `DmocSolution`), the ``problem``, the
    refined trajectory's ``cost`` in the library's units (Σ h(|u|² + w_t) over the inputs), the plan's
    ``plan_cost``, and the refined knots' ``min_clearance`` (SceneGraph)."""

    problem: object
    solution: object
    cost: float
    plan_cost: float
    min_clearance: float

    @property
    def success(self):
        return bool(self.solution.success)


def plan_guess(plan, problem):
    """The plan sampled at the problem's N + 1 knots as a `DiscreteTrajectory` guess."""
    model = plan.model
    states, controls = plan.states, plan.controls
    K, N = len(controls), problem.N
    n, dim = model.vehicle.group.n, model.vehicle.group.dim
    index = np.round(np.linspace(0, K, N + 1)).astype(int)
    g = model.configuration(states[index])
    nu = states[index, n * n : n * n + dim]
    xi = (nu[:-1] + nu[1:]) / 2
    blocks = [controls[a : max(b, a + 1)].mean(axis=0) for a, b in zip(index[:-1], index[1:])]
    h = plan.duration / N
    return DiscreteTrajectory(g, xi, np.array(blocks), h, problem.force_rule)


def refine_plan(
    plan,
    world=None,
    N=60,
    margin=0.0,
    duration=(0.5, 1.5),
    solver="snopt",
    velocity_bounds=None,
    control_bounds=None,
    solver_options=None,
    between_knots=4,
):
    """Refines a roadmap `Plan` with DMOC (module docstring); the bounds default to the model's
    (`PlanningModel.bounds`). Returns a `Refinement`."""
    from dgmc_drake.geometry import add_clearance_constraints
    from dgmc_drake.optimization import DmocProblem

    model = plan.model
    vehicle = model.vehicle
    if not isinstance(vehicle, LieGroupVehicle):
        raise ValueError(f"refine_plan needs a Lie-group vehicle (DmocProblem); {vehicle.get_name()!r} is not one")
    low, high = (float(v) for v in duration)
    if not 0 < low <= 1 <= high:
        raise ValueError(f"duration must be a (low, high) factor pair with 0 < low <= 1 <= high, got {duration!r}")
    default_velocity, default_control = model.bounds()
    velocity_bounds = default_velocity if velocity_bounds is None else velocity_bounds
    control_bounds = default_control if control_bounds is None else control_bounds
    states = plan.states
    n, dim = vehicle.group.n, vehicle.group.dim
    start = (model.configuration(states[0]), states[0, n * n : n * n + dim])
    goal = (model.configuration(states[-1]), states[-1, n * n : n * n + dim])
    # the library's cost Σ h(|u|² + w_t): DmocProblem's effort is Σ (h/2) W|u|², so W = 2, and w_t T
    problem = DmocProblem(
        vehicle,
        N,
        start,
        goal,
        duration=(low * plan.duration, high * plan.duration),
        effort_weight=2.0,
        time_weight=model.time_weight,
        velocity_bounds=velocity_bounds,
        control_bounds=control_bounds,
    )
    if world is not None:
        add_clearance_constraints(problem, world, margin, between_knots=between_knots)
    solution = problem.solve(solver, initial_guess=plan_guess(plan, problem), solver_options=solver_options)
    trajectory = solution.trajectory
    inputs = trajectory.controls[:, model.input_indices]
    cost = float(trajectory.h * (np.sum(inputs**2) + model.time_weight * len(inputs)))
    clearance = world.min_clearance(trajectory.g) if world is not None else np.inf
    return Refinement(problem, solution, cost, plan.cost, float(clearance))
