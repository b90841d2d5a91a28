"""Global planning with DMOC motion primitives and sampling-based roadmaps (thesis Ch. 4).

- `models`: what a planner needs from a vehicle (symmetry G', trims, maneuvers): `PointMassModel`,
  `CarModel`, `HelicopterModel`.
- `primitives`: `Primitive`, `PrimitiveLibrary`, `build_library` (trim primitives with coasting times
  τ_min·2^i, maneuvers as the best of seeded DMOC solves, saved as JSON keyed by a hash).
- `roadmap`: `Planner` — RRT exploration (Fig. 4.2) and the incremental roadmap (Fig. 4.3) with greedy
  sequencing of primitives as `Extend` (Sec. 4.4.2), SceneGraph collision checks, cost bounds, goal
  connection and pruning, an anytime interface; `Plan`, the best path found.
- `anytime`: `AnytimePlanner`, the planners' one interface: ``run(time_budget, *, max_nodes, max_iterations,
  cost_target, callback)``, ``history`` of typed improvements (`Improvement`, `CoverageImprovement`,
  `SearchImprovement`), ``elapsed_s``; `Planner`, `CoveragePlanner` and `TargetSearchPlanner` are ones.
- `uncertainty`: the helicopter under external-force disturbances localising from beacons (Sec. 4.6):
  LQG covariance along paths, terrain collision risk, `RiskPlanner`, the Monte-Carlo check.
"""

from dgmc_drake.planning.anytime import AnytimePlanner, CoverageImprovement, Improvement, SearchImprovement
from dgmc_drake.planning.models import CarModel, HelicopterModel, Maneuver, PlanningModel, PointMassModel, Trim
from dgmc_drake.planning.primitives import Primitive, PrimitiveLibrary, build_library, library_key

__all__ = [
    "AnytimePlanner",
    "Improvement",
    "CoverageImprovement",
    "SearchImprovement",
    "PlanningModel",
    "PointMassModel",
    "CarModel",
    "HelicopterModel",
    "Trim",
    "Maneuver",
    "Primitive",
    "PrimitiveLibrary",
    "build_library",
    "library_key",
]
