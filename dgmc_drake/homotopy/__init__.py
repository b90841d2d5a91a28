"""Homotopy continuation of hard constraints (thesis Ch. 5): the embedding method (5.1) with an adaptive
step in λ (`embed`), the predictor–corrector method (5.2) for root-finding homotopies (`trace`), and the
deformations of Sec. 5.3 (obstacles, terrain, the nonholonomic relaxation's weight)."""

from dgmc_drake.homotopy.continuation import solve_by_continuation
from dgmc_drake.homotopy.deformations import mountain_centre, relaxation_weight, shrunk, smooth_heights, smoothed
from dgmc_drake.homotopy.embedding import Chain, HomotopyFailure, Stage, StageOutcome, embed
from dgmc_drake.homotopy.predictor_corrector import TraceFailure, TracePoint, TraceResult, tangent, trace

__all__ = [
    "Chain",
    "HomotopyFailure",
    "Stage",
    "StageOutcome",
    "TraceFailure",
    "TracePoint",
    "TraceResult",
    "embed",
    "mountain_centre",
    "relaxation_weight",
    "shrunk",
    "smooth_heights",
    "smoothed",
    "solve_by_continuation",
    "tangent",
    "trace",
]
