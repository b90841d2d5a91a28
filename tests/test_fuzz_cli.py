"""Fuzz of the `dgmc` command line: every option of every program (``run`` and ``bench``) with bad values.

Each case must end in a clear refusal: exit code 2, argparse's usage lines and one ``error:`` line naming
the option (or one ``dgmc: ...`` line), no traceback, within seconds. Values are drawn by hypothesis
from NaN, ±inf, ±1e300, 0, −1, '', 'abc', 1e9 for integers and huge strings; a value counts as bad for an
option when the option's own argparse type refuses it (checked in-process first, so no case can start a
solve). The bulk runs in-process through `dgmc_drake.cli.main` (parsing happens before any work); a few
end-to-end cases run ``python -m dgmc_drake.cli`` in subprocesses, among them the library's own checks
(``--N`` beyond `dgmc_drake.limits.MAX_SEGMENTS`) and one good run with a small ``--N``.
"""

import argparse
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dgmc_drake import cli

BAD_VALUES = (
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e300",
    "-1e300",
    "1e400",
    "0",
    "-1",
    "-0.5",
    "",
    "abc",
    "1e9",
    "1.5",
    "9" * 5000,
    "x" * 100_000,
    "1,nan",
    "1,,2",
)
"""Candidates; each option is fuzzed with those its own type refuses."""

TIMEOUT_S = 120
"""Wall-clock limit of one subprocess case (the machine is shared; a refusal takes a few seconds)."""


def _cases():
    """(command, program, option string, action) for every typed or choice option of every program."""
    found = []
    for name, module in cli.programs().items():
        for command in ("run", "bench"):
            if not hasattr(module, command):
                continue
            parser = cli._program_parser(command, name, module)
            for action in parser._actions:
                if not action.option_strings or action.nargs == 0:
                    continue  # positionals, flags
                if action.type is None and action.choices is None:
                    continue  # free text: paths and names, checked by their loaders
                found.append((command, name, action.option_strings[-1], action))
    return found


CASES = _cases()


def _refused(action, value):
    """True when the option's argparse type (or its choices) refuses ``value``."""
    try:
        parsed = action.type(value) if action.type is not None else value
    except (argparse.ArgumentTypeError, ValueError, TypeError, OverflowError):
        return True
    return action.choices is not None and parsed not in action.choices


def _arguments(action, value):
    count = action.nargs if isinstance(action.nargs, int) else 1
    good = [] if count == 1 else [_good_value(action)] * (count - 1)
    return [f"{action.option_strings[-1]}={value}"] + good if count == 1 else [action.option_strings[-1], *good, value]


def _good_value(action):
    default = action.default
    if isinstance(default, (list, tuple)):
        return str(default[0])
    return str(default if default is not None else 1)


def _check_refusal(code, err, label, echo_limit=True):
    assert code == 2, f"{label}: exit code {code}, expected 2\n{err[-2000:]}"
    assert "Traceback" not in err, f"{label}: traceback\n{err[-2000:]}"
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines, f"{label}: no message"
    last = lines[-1]
    assert last.startswith("dgmc") and ("error:" in last or last.startswith("dgmc: ")), f"{label}: {last!r}"
    if last.startswith("dgmc: "):
        assert len(lines) == 1, f"{label}: more than one line\n{err}"
    else:  # argparse: usage lines, then one error line
        assert lines[0].startswith("usage:") and all(line.startswith(" ") for line in lines[1:-1]), f"{label}\n{err}"
    if echo_limit:  # the programs' shared types shorten a huge value (argparse's int and choices echo it whole)
        assert len(last) < 400, f"{label}: the message echoes too much ({len(last)} characters)"


def test_cases_cover_the_programs():
    programs = {name for _, name, _, _ in CASES}
    assert {"so3-reorientation", "interpolate", "snakeboard-gait", "so3-monte-carlo", "bugtrap"} <= programs
    assert len(CASES) > 60


PROGRAM_CASES = [case for case in CASES if not (case[0] == "run" and case[2] in ("--seed", "--N"))]
"""The programs' own options (``--seed`` and ``--N`` of ``run`` are `dgmc_drake.cli`'s common ones)."""


@pytest.mark.parametrize(
    "command, name, option, action", PROGRAM_CASES, ids=[f"{c}-{n}-{o}" for c, n, o, _ in PROGRAM_CASES]
)
def test_numeric_options_use_the_shared_types(command, name, option, action):
    """No program option is parsed by a bare float or int (NaN, inf and 1e300 would pass)."""
    assert action.type not in (float, int), f"{command} {name} {option}: type={action.type.__name__}"


@pytest.mark.parametrize("command, name, option, action", CASES, ids=[f"{c}-{n}-{o}" for c, n, o, _ in CASES])
@settings(
    max_examples=4,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.filter_too_much, HealthCheck.too_slow],
)
@given(data=st.data())
def test_bad_values_are_refused_in_process(command, name, option, action, data, capsys):
    bad = [v for v in BAD_VALUES if _refused(action, v)]
    if not bad:
        return
    floats = st.floats(allow_nan=True, allow_infinity=True).map(repr).filter(lambda v: _refused(action, v))
    value = data.draw(st.one_of(st.sampled_from(bad), floats), label="value")
    arguments = [command, name, *_arguments(action, value)]
    capsys.readouterr()
    began = time.perf_counter()
    code = cli.main(arguments)
    assert time.perf_counter() - began < 10, f"{arguments}: the refusal took {time.perf_counter() - began:.1f} s"
    err = capsys.readouterr().err
    _check_refusal(
        code,
        err,
        f"dgmc {command} {name} {option} {value[:40]!r}",
        echo_limit=getattr(action.type, "__module__", None) == "dgmc_drake.programs._options",
    )


SUBPROCESS_CASES = [
    # (arguments, expected exit codes): the three programs that used to exit 1, one option of each kind,
    # the library's own limit on N (the CLI's parser or DmocProblem refuses it, before any allocation)
    (["run", "so3-reorientation", "--duration", "-1"], {2}),
    (["run", "interpolate", "--duration", "0"], {2}),
    (["run", "snakeboard-gait", "--duration", "nan"], {2}),
    (["run", "bugtrap", "--cost-target", "nan"], {2}),
    (["run", "so3-reorientation", "--N", "3000000"], {2}),
    (["run", "so3-reorientation", "--stages", "2"], {2}),  # a ValueError from run: dgmc: ...
    (["bench", "so3-monte-carlo", "--timeout", "inf"], {2}),
    (["run", "interpolate", "--N", "4"], {0}),  # a good value with a small N: solved, exit 0
]


def _run(arguments):
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    completed = subprocess.run(
        [sys.executable, "-m", "dgmc_drake.cli", *arguments], capture_output=True, text=True, timeout=TIMEOUT_S, env=env
    )
    return completed.returncode, completed.stdout, completed.stderr


def test_end_to_end_cases():
    with ThreadPoolExecutor(max_workers=2) as pool:
        outcomes = list(pool.map(_run, [arguments for arguments, _ in SUBPROCESS_CASES]))
    for (arguments, expected), (code, out, err) in zip(SUBPROCESS_CASES, outcomes):
        label = "dgmc " + " ".join(arguments)
        assert "Traceback" not in err and "Traceback" not in out, f"{label}: traceback\n{err[-2000:]}"
        assert code in expected, f"{label}: exit code {code}, expected {expected}\n{err[-2000:]}"
        if code == 2:
            _check_refusal(code, err, label)
