"""The argparse types of the programs' options: one definition of each value check.

Every numeric option of a program is parsed by one of these, so a bad value is refused by the parser
before any work starts, with one line that names the option and the value (argparse's ``error:`` line,
exit code 2):

- `finite_float`: a number, not NaN or ±inf, at most `dgmc_drake.limits.MAX_MAGNITUDE` in magnitude;
  `finite_cost`: the same without the magnitude bound (costs and cost targets);
- `bounded_float(lo, hi)`: a `finite_float` in [lo, hi] (``lo_open``/``hi_open`` exclude an end);
  `positive_float` (> 0) and `nonnegative_float` (≥ 0) are the common cases;
- `bounded_int(lo, hi)`: an integer in [lo, hi]; `positive_int`, `nonnegative_int`, `count` and
  `optional_count` (1 or 0 to `MAX_COUNT`), `workers`, and `segments` (2 ≤ N ≤ `dgmc_drake.limits.MAX_SEGMENTS`);
- `number_list(item)`: a comma-separated, non-empty list of values of the type ``item``.
"""

import argparse
import math

from dgmc_drake.batch import workers_option
from dgmc_drake.limits import MAX_COUNT, MAX_MAGNITUDE, MAX_SEGMENTS

_SHOWN = 40
"""Longest piece of a refused value echoed in a message."""


def _shown(text):
    """The value as typed, shortened to `_SHOWN` characters."""
    text = str(text)
    return repr(text) if len(text) <= _SHOWN else repr(text[:_SHOWN]) + f"... ({len(text)} characters)"


def _bounds_text(lo, hi, lo_open, hi_open):
    lo_text, hi_text = (
        str(v) if isinstance(v, int) else f"{v:g}" for v in (lo if lo is not None else 0, hi if hi is not None else 0)
    )
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{lo_text}, {hi_text}{')' if hi_open else ']'}"
    if lo is not None:
        return (
            ("positive" if lo == 0 else f"above {lo_text}")
            if lo_open
            else ("non-negative" if lo == 0 else f"at least {lo_text}")
        )
    return f"below {hi_text}" if hi_open else f"at most {hi_text}"


def finite_cost(text):
    """A finite number of any magnitude (a cost, or a target for one), or an `argparse.ArgumentTypeError`."""
    try:
        value = float(text)
    except (TypeError, ValueError, OverflowError):
        raise argparse.ArgumentTypeError(f"expected a number, got {_shown(text)}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {_shown(text)}")
    return value


def finite_float(text):
    """A finite number of magnitude at most `MAX_MAGNITUDE`, or an `argparse.ArgumentTypeError`."""
    value = finite_cost(text)
    if abs(value) > MAX_MAGNITUDE:
        raise argparse.ArgumentTypeError(f"must be at most {MAX_MAGNITUDE:g} in magnitude, got {_shown(text)}")
    return value


def bounded_float(lo=None, hi=None, lo_open=False, hi_open=False):
    """The argparse type of a `finite_float` in [lo, hi] (an end None: unbounded there; ``lo_open`` /
    ``hi_open``: that end excluded)."""

    def parse(text):
        value = finite_float(text)
        if (lo is not None and (value <= lo if lo_open else value < lo)) or (
            hi is not None and (value >= hi if hi_open else value > hi)
        ):
            raise argparse.ArgumentTypeError(f"must be {_bounds_text(lo, hi, lo_open, hi_open)}, got {_shown(text)}")
        return value

    parse.__name__ = "number"
    return parse


positive_float = bounded_float(0.0, lo_open=True)
"""A `finite_float` above 0 (durations, speeds, radii, gains)."""

nonnegative_float = bounded_float(0.0)
"""A `finite_float` of at least 0 (margins, weights, standard deviations)."""


def bounded_int(lo=None, hi=None, why=""):
    """The argparse type of an integer in [lo, hi] (an end None: unbounded there); ``why`` is added to the
    message of a value out of range."""

    def parse(text):
        try:
            value = int(str(text).strip())
        except (TypeError, ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"expected an integer, got {_shown(text)}") from None
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(
                f"must be an integer {_bounds_text(lo, hi, False, False)}"
                f"{f' ({why})' if why else ''}, got {_shown(text)}"
            )
        return value

    parse.__name__ = "integer"
    return parse


positive_int = bounded_int(1)
"""An integer of at least 1 (counts of runs, seeds, goals, workers)."""

nonnegative_int = bounded_int(0)
"""An integer of at least 0 (seeds, counts where 0 skips a part)."""

count = bounded_int(1, MAX_COUNT)
"""A count of at least 1 and at most `MAX_COUNT` (runs, seeds, goals, particles, vehicles)."""

optional_count = bounded_int(0, MAX_COUNT)
"""A `count` where 0 skips that part of a benchmark."""

workers = workers_option
"""A number of worker processes, as `dgmc_drake.batch` allows (`WORKERS_PER_CORE` per core)."""

segments = bounded_int(2, MAX_SEGMENTS)
"""A number of trajectory segments N: 2 ≤ N ≤ `MAX_SEGMENTS`."""


def number_list(item):
    """The argparse type of a non-empty comma-separated list of values parsed by ``item`` (one of the
    types above); an entry that ``item`` refuses is named by its position."""

    def parse(text):
        parts = str(text).split(",")
        if not str(text).strip() or len(parts) > MAX_SEGMENTS:
            raise argparse.ArgumentTypeError(f"expected a comma-separated list of values, got {_shown(text)}")
        values = []
        for index, part in enumerate(parts):
            try:
                values.append(item(part))
            except argparse.ArgumentTypeError as error:
                raise argparse.ArgumentTypeError(f"entry {index + 1}: {error}") from None
        return values

    parse.__name__ = "list"
    return parse


def require_measured(program, records):
    """Ends a benchmark with exit code 1 (`dgmc_drake.cli.Failure`, naming the cause) when none of its
    `dgmc_drake.batch` runs returned: every run timed out (``--timeout S`` too short), raised or crashed,
    so there is no measurement to report. A benchmark with some runs measured reports those, and counts
    the others as failed runs."""
    failed = [record for record in records if record["status"] != "ok"]
    if records and len(failed) == len(records):
        statuses = sorted({record["status"] for record in failed})
        from dgmc_drake.cli import Failure

        raise Failure(
            f"bench {program}: nothing was measured: all {len(records)} runs ended without a result "
            f"({', '.join(statuses)}); with --timeout, give each run more time"
        )
