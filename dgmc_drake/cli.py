"""The ``dgmc`` command: list, run and benchmark the ready-posed programs, launch tutorials.

    dgmc list
    dgmc run NAME [--solver {snopt,ipopt}] [--N N] [--seed S] [--out FILE.json] [--overwrite-failed]
                  [--html FILE.html] [--meshcat | --no-meshcat] [--plots DIR] [program options]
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

Output files. Every option naming a file the command writes (`OUTPUT_OPTIONS`: ``--out``,
``--html``, a bench's ``--plot``, a batch program's ``--stream``) is checked before any work starts
(`dgmc_drake.results.check_output_path`): the name is not empty, its folder exists (it is not
created, unlike ``--plots DIR``) and is writable, and the path is absent or a regular file the user
may write (a symbolic link, FIFO, device, directory or read-only file is refused); two options may
not name the same file. A refusal is one line and exit code 2, before anything is solved. Files are
written atomically and keep an existing file's permissions. Should writing ``--out`` still fail at
the end (a full disk, the folder removed meanwhile), the command says so in one line, prints the run's
summary line (success, status) so the outcome is not lost silently, and exits with 2; the old file,
if any, is left as it was.

A failed re-run keeps a good result: when ``--out FILE.json`` holds a result with ``success: true``
and the new run reports ``success: false``, FILE.json is kept and the failed result is written beside
it as ``FILE.failed.json`` (the suffix ``.json`` replaced, or ``.failed.json`` appended), which
stderr says; the exit code is 1. ``--overwrite-failed`` replaces FILE.json anyway. A failed run over
a missing, failed or unreadable file writes FILE.json as before.

Exit codes: 0 on success, 1 when a run reports ``success: false`` (its file is still written), 2 for
usage errors such as an unknown program name (the message lists the known names), a bad value that
the library rejects (a `ValueError`, e.g. ``--N 1``: the message names the field and the value; ``--N``
above `dgmc_drake.limits.MAX_SEGMENTS` is refused by the parser), a refused output path, or a
tutorial's stored data file that fails its checks (`dgmc_drake.results.FileError`); 130 when
interrupted with Ctrl-C. A program that cannot do its work raises `Failure` (exit code 1, one line).
"""

import argparse
import importlib
import importlib.util
import os
import pkgutil
import runpy
import sys
from pathlib import Path

from dgmc_drake import limits, results

COMMON_OPTIONS = ("solver", "N", "seed", "out", "html", "meshcat")
SOLVERS = ("snopt", "ipopt")
OUTPUT_OPTIONS = ("out", "html", "plot", "stream")
"""Destinations of the options that name a file the command writes, checked before any work starts."""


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


class Failure(Exception):
    """A run or benchmark that could not do its work (e.g. a benchmark whose runs all timed out, a peer
    that is not installed): reported in one line on stderr with exit code 1."""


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


def _shown(text, width=40):
    """A typed value for an error message, cut to ``width`` characters."""
    return repr(text) if len(text) <= width else repr(text[:width]) + "..."


def _positive_int(text, maximum=None):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {_shown(text)}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    if maximum is not None and value > maximum:
        raise argparse.ArgumentTypeError(f"expected at most {maximum}, got {value}")
    return value


def _segments(text):
    """``--N``: a positive integer of at most `limits.MAX_SEGMENTS`."""
    return _positive_int(text, limits.MAX_SEGMENTS)


def _seed(text):
    """``--seed``: a non-negative integer below 2³² (numpy's seeds)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {_shown(text)}") from None
    if not 0 <= value < 2**32:
        raise argparse.ArgumentTypeError(f"expected an integer from 0 to {2**32 - 1}, got {_shown(text)}")
    return value


def _add_common(parser, names):
    if "solver" in names:
        parser.add_argument("--solver", choices=SOLVERS, default="snopt", help="NLP solver (default snopt)")
    if "N" in names:
        parser.add_argument(
            "--N", type=_segments, default=None, help=f"number of trajectory segments (at most {limits.MAX_SEGMENTS})"
        )
    if "seed" in names:
        parser.add_argument("--seed", type=_seed, default=0, help="random seed (default 0)")
    parser.add_argument("--out", metavar="FILE.json", default=None, help="write the result file here")
    if "html" in names:
        parser.add_argument("--html", metavar="FILE.html", default=None, help="write a self-contained Meshcat replay")
    if "meshcat" in names:
        parser.add_argument(
            "--meshcat",
            action=argparse.BooleanOptionalAction,
            default=False,
            help="open a live Meshcat view (default: off)",
        )


def _program_parser(command, name, module):
    parser = argparse.ArgumentParser(prog=f"dgmc {command} {name}", description=module.SUMMARY)
    if command == "run":
        _add_common(parser, set(getattr(module, "COMMON_OPTIONS", ())))
        parser.add_argument(
            "--overwrite-failed",
            action="store_true",
            help="let a failed run replace a successful --out file (default: write FILE.failed.json beside it)",
        )
    else:
        _add_common(parser, set())
        parser.add_argument("--quick", action="store_true", help="a short run (for tests), not a measurement")
    if command == "run" or hasattr(module, "plot"):
        what = "the trajectory and task figures" if command == "run" else "the benchmark's figures"
        parser.add_argument(
            "--plots", metavar="DIR", default=None, help=f"write {what} as PNG here (created if missing)"
        )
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
    try:
        options = _program_parser(command, arguments.name, module).parse_args(arguments.rest)
    except SystemExit as stop:  # argparse has printed its usage and one "error:" line (2), or --help (0)
        return stop.code
    try:
        _check_outputs(command, arguments.name, options)
        if getattr(options, "meshcat", False) or getattr(options, "html", None):
            from dgmc_drake.viz.meshcat_draw import meshcat_host

            meshcat_host()  # a bad DGMC_MESHCAT_HOST is refused now, not after the solve
    except ValueError as error:
        raise UsageError(f"{command} {arguments.name}: {error}") from None
    plots = _plots_directory(options.plots) if getattr(options, "plots", None) is not None else None
    try:
        record = getattr(module, command)(options)
    except ValueError as error:  # the library's bad-input errors name the field and the value
        raise UsageError(f"{command} {arguments.name}: {error}") from None
    if command == "run":
        record = {"program": arguments.name, **record}
    summary = f"{arguments.name}: success={record['success']} status={record['status']}" if command == "run" else None
    target = options.out
    if (
        target is not None
        and command == "run"
        and not record["success"]
        and not options.overwrite_failed
        and _holds_success(target)
    ):
        target = str(failed_path(target))
        print(
            f"{command} {arguments.name}: the run failed; keeping the successful result in {options.out} and writing "
            f"this one to {target} (--overwrite-failed replaces it)",
            file=sys.stderr,
        )
    # --out first, so a figure that cannot be drawn loses no result
    if target is not None and not _write(command, arguments.name, record, target, summary):
        return 2
    if plots is not None:
        try:
            record["plots"] = _plot(command, arguments.name, module, record, plots)
        except Exception as error:  # a figure is a by-product: say what failed, keep the result
            print(
                f"{command} {arguments.name}: --plots {str(plots)!r}: could not draw the figures "
                f"({type(error).__name__}: {error})",
                file=sys.stderr,
            )
            if target is not None:
                print(f"the result is in {target}", file=sys.stderr)
            return 2
        if target is not None and not _write(command, arguments.name, record, target, summary, quiet=True):
            return 2
    if command == "run":
        print(summary)
        return 0 if record["success"] else 1
    return 0


def _check_outputs(command, name, options):
    """Every output file option (`OUTPUT_OPTIONS`) names a writable file (`results.check_output_path`);
    no two outputs, and no output and an input file (any other option naming an existing file, e.g.
    ``--scene``), are the same file; the failed-run file beside ``--out`` and the ``--plots`` figures
    do not clash with them either. A `ValueError` otherwise."""
    named = {}

    def claim(label, path):
        same = next((other for other, known in named.items() if known == path.resolve()), None)
        if same is not None:
            raise ValueError(f"{label}: the same file as {same}")
        named[label] = path.resolve()

    for dest, value in vars(options).items():  # inputs first: an output must not replace one
        if dest not in (*OUTPUT_OPTIONS, "plots") and isinstance(value, str) and value and os.path.isfile(value):
            named[f"--{dest.replace('_', '-')} (an input)"] = Path(value).resolve()
    for dest in OUTPUT_OPTIONS:
        value = getattr(options, dest, None)
        if value is not None:
            claim(f"--{dest} {_shown(value)}", results.check_output_path(value, f"--{dest}"))
    out = getattr(options, "out", None)
    if command == "run" and out is not None and not getattr(options, "overwrite_failed", False) and os.path.isfile(out):
        beside = failed_path(out)  # written there if this run fails while --out holds a success
        claim(
            f"the failed-run file {str(beside)!r} beside --out",
            results.check_output_path(beside, "the failed-run file"),
        )
    plots = getattr(options, "plots", None)
    if plots:
        stem = name.replace("-", "_")
        for label, path in list(named.items()):
            inside = path.parent == Path(plots).resolve() and path.name in (
                f"{stem}_trajectory.png",
                f"{stem}_task.png",
            )
            if path == Path(plots).resolve() or inside:
                raise ValueError(f"{label}: {'is the --plots folder' if not inside else 'is a figure --plots writes'}")


def failed_path(path):
    """Where a failed run's result goes when ``path`` holds a successful one: FILE.failed.json."""
    path = Path(path)
    return (
        path.with_name(path.stem + ".failed.json")
        if path.suffix == ".json"
        else path.with_name(path.name + ".failed.json")
    )


def _holds_success(path):
    """Whether ``path`` is a readable result file with ``success: true``."""
    try:
        return results.read_result(path)["success"] is True
    except ValueError:
        return False


def _write(command, name, record, path, summary, quiet=False):
    """Writes the record to ``path`` (a result for run, a table for bench); on failure says so in one
    line, prints the run's summary so the outcome is not lost, and returns False."""
    write = results.write_result if command == "run" else results.write_json_atomic
    try:
        write(path, record, field="--out", parents=False)
    except ValueError as error:
        print(f"dgmc: {command} {name}: {error}; the result was not written", file=sys.stderr)
        if summary:
            print(summary)
        return False
    if not quiet:
        print(f"wrote {path}")
    return True


def _plots_directory(text):
    """The ``--plots`` directory, created if missing; a clear `UsageError` if it cannot be."""
    if not text.strip():
        raise UsageError("--plots '': the directory name is empty")
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise UsageError(f"--plots {text!r}: that path is a file, not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UsageError(f"--plots {text!r}: cannot create that directory ({error.strerror or error})") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise UsageError(f"--plots {text!r}: that directory is not writable")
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
        print(
            f"{name}: nothing to plot (no trajectory of two or more knots on SO(3), SE(2), SE(3), R² or R³, no history)"
        )
    return [str(path) for path in written]


def _tutorial(arguments):
    path = _lookup("tutorial", arguments.name, tutorials())
    sys.argv = [str(path)]
    try:
        from dgmc_drake.viz.interactive import plots_dir
        from dgmc_drake.viz.meshcat_draw import meshcat_host

        meshcat_host(), plots_dir(create=False)  # the environment's settings, before any work
        runpy.run_path(str(path), run_name="__main__")
    except ValueError as error:  # a setting or a stored data file that fails its checks: one line
        raise UsageError(f"tutorial {arguments.name}: {error}") from None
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
    except Failure as error:
        print(f"dgmc: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # Ctrl-C: files written so far are whole (atomic), nothing else is
        print("dgmc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
