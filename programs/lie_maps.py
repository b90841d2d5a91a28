"""Benchmark: closed-form maps of SO(3), SE(2), SE(3) against the generic matrix-group ones
(scipy expm / Van Loan / linear solves), and the Cayley map against the exponential, side by side."""

import time

import numpy as np

from dgmc_drake.lie import SE2, SE3, SO3, MatrixGroup
from dgmc_drake.programs._options import count

SUMMARY = "closed-form vs generic Lie-group maps, cay vs exp: time per call, ratios (bench only)"

MAPS = ("exp", "cay", "dexp_inv", "dcay_inv", "log", "cay_inv")


def add_arguments(parser):
    parser.add_argument("--batch", type=count, default=256, help="elements per call (default 256)")
    parser.add_argument("--repeats", type=count, default=7, help="timed repeats, the median is kept (default 7)")


def _median_time(function, argument, repeats):
    times = []
    for _ in range(repeats):
        began = time.perf_counter()
        function(argument)
        times.append(time.perf_counter() - began)
    return float(np.median(times))


def bench(options):
    batch, repeats = (16, 2) if options.quick else (options.batch, options.repeats)
    rng = np.random.default_rng(0)
    rows = []
    for group in (SO3, SE2, SE3):
        generic = MatrixGroup(group.basis, name=f"generic {group.name}")
        x = rng.normal(size=(batch, group.dim))
        arguments = {"exp": x, "cay": x, "dexp_inv": x, "dcay_inv": x, "log": group.exp(x), "cay_inv": group.cay(x)}
        for name in MAPS:
            closed = _median_time(getattr(group, name), arguments[name], repeats)
            other = _median_time(getattr(generic, name), arguments[name], repeats)
            rows.append(
                {
                    "group": group.name,
                    "map": name,
                    "batch": batch,
                    "closed_form_s": closed,
                    "generic_s": other,
                    "speedup": other / closed,
                }
            )
    print(f"{'group':<5} {'map':<9} {'closed form [us/elem]':>22} {'generic [us/elem]':>18} {'speed-up':>9}")
    for row in rows:
        print(
            f"{row['group']:<5} {row['map']:<9} {1e6 * row['closed_form_s'] / batch:>22.2f} "
            f"{1e6 * row['generic_s'] / batch:>18.2f} {row['speedup']:>9.1f}"
        )
    ratios = {}
    for group in ("SO3", "SE2", "SE3"):
        times = {row["map"]: row["closed_form_s"] for row in rows if row["group"] == group}
        ratios[group] = {
            "exp_over_cay": times["exp"] / times["cay"],
            "dexp_inv_over_dcay_inv": times["dexp_inv"] / times["dcay_inv"],
        }
        print(
            f"{group}: exp/cay time {ratios[group]['exp_over_cay']:.2f}, "
            f"dexp_inv/dcay_inv time {ratios[group]['dexp_inv_over_dcay_inv']:.2f}"
        )
    return {
        "benchmark": "lie-maps",
        "quick": bool(options.quick),
        "batch": batch,
        "repeats": repeats,
        "rows": rows,
        "closed_form_ratios": ratios,
    }
