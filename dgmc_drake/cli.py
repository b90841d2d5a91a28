"""The ``dgmc`` command: list, run and benchmark the ready-posed programs, launch tutorials.

    dgmc list
    dgmc run NAME [--solver {snopt,ipopt}] [--N N] [--seed S] [--out FILE.json] [--html FILE.html]
                  [--meshcat | --no-meshcat] [--plots DIR] [program options]
    dgmc bench NAME [--out FILE.json] [--quick] [--plots DIR] [program options]
    dgmc tutorial NAME

A program is a module of ``programs/`` (installed as `dgmc_drake.programs`) defining

- ``SUMMARY``: one line for ``dgmc list``;
- ``COMMON_OPTIONS``: the subset of {"solver", "N", "seed", "out", "html", "meshcat"} it honours
  (``--out`` is always honoured; options a program does not take are refused by the parser);
- ``add_arguments(parser)``: its own options (optional);
- ``run(options) -> dict``: a result record (`dgmc_drake.results.RESULT_KEYS`), and/or
  ``bench(options) -> dict``: a benchmark table;
- ``plot(record, directory) -> [paths]``: the benchmark's figures as PNG (optional; a bench takes
  ``--plots DIR`` only when its program has one).

``--plots DIR`` (created if missing; a path that is a file is refused) writes PNGs there after the run:
for ``run``, `dgmc_drake.viz.plots.plot_result` of the result record (``NAME_trajectory.png``: states,
controls and control parameters over time; ``NAME_task.png`` for the planning programs: the best cost,
covered area or probability of detection over time); for ``bench``, the program's ``plot``. The paths
written are added to the record under "plots". ``--out`` is written before the figures are drawn (and
again with "plots"), so a figure that fails costs no result: the command then says what failed and
exits with 2.

Exit codes: 0 on success, 1 when a run reports ``success: false`` (its file is still written), 2 for
usage errors such as an unknown program name (the message lists the known names) or a bad value that
the library rejects (a `ValueError`, e.g. ``--N 1``: the message names the field and the value).
"""

import argparse
import importlib
import importlib.util
import pkgutil
import runpy
import sys
from pathlib import Path

from dgmc_drake import results

COMMON_OPTIONS = ("solver", "N", "seed", "out", "html", "meshcat")
SOLVERS = ("snopt", "ipopt")


def _tutorials_dir():
    """The installed `dgmc_drake.tutorials` package's folder (the repository's ``tutorials/`` in an
    editable install); the checkout's ``tutorials/`` when the install predates that package."""
    spec = importlib.util.find_spec("dgmc_drake.tutorials")
    if spec is not None and spec.submodule_search_locations:
        return Path(list(spec.submodule_search_locations)[0])
    return Path(__file__).resolve().parent.parent / "tutorials"


TUTORIALS_DIR = _tutorials_dir()


class UsageError(Exception):
    """Bad command-line use: reported on stderr with exit code 2."""


def programs():
    """{name: module} of every program, names with dashes (module `car_tunnel` is `car-tunnel`)."""
    import dgmc_drake.programs as package

    found = {}
    for info in pkgutil.iter_modules(package.__path__):
        if not info.name.startswith("_"):
            found[info.name.replace("_", "-")] = importlib.import_module(f"{package.__name__}.{info.name}")
    return dict(sorted(found.items()))


def tutorials():
    """{name: path} of the tutorials (``tutorials/NN_name.py``; name without the number prefix)."""
    if not TUTORIALS_DIR.is_dir():
        return {}
    found = {}
    for path in sorted(TUTORIALS_DIR.glob("[0-9]*_*.py")):
        found[path.stem.split("_", 1)[1].replace("_", "-")] = path
    return found


def _lookup(kind, name, known):
    if name not in known:
        listing = ", ".join(known) if known else "none yet"
        raise UsageError(f"unknown {kind} {name!r}; known {kind}s: {listing}")
    return known[name]


def _positive_int(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _add_common(parser, names):
    if "solver" in names:
        parser.add_argument("--solver", choices=SOLVERS, default="snopt", help="NLP solver (default snopt)")
    if "N" in names:
        parser.add_argument("--N", type=_positive_int, default=None, help="number of trajectory segments")
    if "seed" in names:
        parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--out", metavar="FILE.json", default=None, help="write the result file here")
    if "html" in names:
        parser.add_argument("--html", metavar="FILE.html", default=None, help="write a self-contained Meshcat replay")
    if "meshcat" in names:
        parser.add_argument("--meshcat", action=argparse.BooleanOptionalAction, default=False,
                            help="open a live Meshcat view (default: off)")


def _program_parser(command, name, module):
    parser = argparse.ArgumentParser(prog=f"dgmc {command} {name}", description=module.SUMMARY)
    if command == "run":
        _add_common(parser, set(getattr(module, "COMMON_OPTIONS", ())))
    else:
        _add_common(parser, set())
        parser.add_argument("--quick", action="store_true", help="a short run (for tests), not a measurement")
    if command == "run" or hasattr(module, "plot"):
        what = "the trajectory and task figures" if command == "run" else "the benchmark's figures"
        parser.add_argument("--plots", metavar="DIR", default=None, help=f"write {what} as PNG here (created if missing)")
    if hasattr(module, "add_arguments"):
        module.add_arguments(parser)
    return parser


def _list(_):
    known = programs()
    width = max([len(name) for name in known] + [len(name) for name in tutorials()] + [8])
    print("programs (dgmc run NAME / dgmc bench NAME):")
    for name, module in known.items():
        kinds = "/".join(kind for kind in ("run", "bench") if hasattr(module, kind))
        print(f"  {name:<{width}}  {'[' + kinds + ']':<11}  {module.SUMMARY}")
    print("tutorials (dgmc tutorial NAME):")
    for name, path in tutorials().items() or [("(none yet)", None)]:
        print(f"  {name:<{width}}  {path.name if path else ''}")
    return 0


def _execute(command, arguments):
    known = programs()
    module = _lookup("program", arguments.name, known)
    if not hasattr(module, command):
        able = [name for name, m in known.items() if hasattr(m, command)]
        raise UsageError(f"program {arguments.name!r} has no {command}; programs with one: {', '.join(able) or 'none'}")
    options = _program_parser(command, arguments.name, module).parse_args(arguments.rest)
    plots = _plots_directory(options.plots) if getattr(options, "plots", None) else None
    try:
        record = getattr(module, command)(options)
    except ValueError as error:  # the library's bad-input errors name the field and the value
        raise UsageError(f"{command} {arguments.name}: {error}") from None
    if command == "run":
        record = {"program": arguments.name, **record}
    write = results.write_result if command == "run" else results.write_json_atomic
    if options.out:  # first, so a figure that cannot be drawn loses no result
        write(options.out, record)
        print(f"wrote {options.out}")
    if plots is not None:
        try:
            record["plots"] = _plot(command, arguments.name, module, record, plots)
        except Exception as error:  # a figure is a by-product: say what failed, keep the result
            print(f"{command} {arguments.name}: --plots {str(plots)!r}: could not draw the figures "
                  f"({type(error).__name__}: {error})", file=sys.stderr)
            if options.out:
                print(f"the result is in {options.out}", file=sys.stderr)
            return 2
        if options.out:
            write(options.out, record)
    if command == "run":
        print(f"{arguments.name}: success={record['success']} status={record['status']}")
        return 0 if record["success"] else 1
    return 0


def _plots_directory(text):
    """The ``--plots`` directory, created if missing; a clear `UsageError` if it cannot be."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise UsageError(f"--plots {text!r}: that path is a file, not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UsageError(f"--plots {text!r}: cannot create that directory ({error.strerror or error})") from None
    return path


def _plot(command, name, module, record, directory):
    from dgmc_drake.viz.plots import plot_result

    if command == "run":
        written = plot_result(record, directory, name.replace("-", "_"))
    else:
        written = module.plot(record, directory)
        written = [written] if isinstance(written, str) else list(written)
    for path in written:
        print(f"wrote {path}")
    if not written:
        print(f"{name}: nothing to plot (no trajectory of two or more knots on SO(3), SE(2), SE(3), R² or R³, no history)")
    return [str(path) for path in written]


def _tutorial(arguments):
    path = _lookup("tutorial", arguments.name, tutorials())
    sys.argv = [str(path)]
    runpy.run_path(str(path), run_name="__main__")
    return 0


def build_parser():
    parser = argparse.ArgumentParser(prog="dgmc", description="Discrete geometric motion control on Drake.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="{list,run,bench,tutorial}")
    commands.add_parser("list", help="list programs and tutorials").set_defaults(handler=_list)
    for command, text in (("run", "run a program"), ("bench", "run a benchmark")):
        sub = commands.add_parser(command, help=text, add_help=False)
        sub.add_argument("name")
        sub.add_argument("rest", nargs=argparse.REMAINDER)
        sub.set_defaults(handler=lambda arguments, command=command: _execute(command, arguments))
    sub = commands.add_parser("tutorial", help="launch a tutorial")
    sub.add_argument("name")
    sub.set_defaults(handler=_tutorial)
    return parser


def main(argv=None):
    arguments = build_parser().parse_args(argv)
    try:
        return arguments.handler(arguments)
    except UsageError as error:
        print(f"dgmc: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
