"""Primitive libraries shipped with the package, one JSON file per default planning model.

`standard_library(model)` returns the library of a planning model from, in order: the shipped file
``<model.name>.json`` here when its key matches the model (the default models of the programs), the
user cache (``$DGMC_CACHE_DIR`` or ``~/.cache/dgmc_drake``, ``libraries/<name>-<key>.json``) when its
key matches, or a fresh build that is then written to the cache. A model whose parameters differ from
the shipped one's gets its own file, never a stale one.

    python -m dgmc_drake.planning.libraries [NAME ...] [--workers N] [--scheduler local|ADDRESS]
                                                     # rebuild the shipped files (minutes)

The maneuver solves of a build run one after another by default; ``--workers N`` (N > 1) or
``--scheduler`` spread them over a local process pool or Dask (`build_library`'s ``workers`` and
``scheduler``; the same library either way).

Settings of the shipped libraries: `SETTINGS` (coasting τ_min = 2h, 5 levels; 3 seeds per maneuver).
"""

import os
import sys
from pathlib import Path

from dgmc_drake import results
from dgmc_drake.planning.primitives import PrimitiveLibrary, build_library, library_key

SETTINGS = {"coasting_steps": 2, "coasting_levels": 5, "seeds": 3, "solver": "snopt"}
FOLDER = Path(__file__).resolve().parent


def cache_root():
    """The user cache of built artefacts: $DGMC_CACHE_DIR or ~/.cache/dgmc_drake."""
    return Path(os.environ.get("DGMC_CACHE_DIR") or (Path.home() / ".cache" / "dgmc_drake"))


def cache_folder():
    """Where built libraries are kept: `cache_root`, then libraries/."""
    return cache_root() / "libraries"


def standard_library(model, progress=True, rebuild=False, workers=1, scheduler=None, **settings):
    """The model's library: shipped, cached or built (module docstring); a build runs its solves on
    ``workers``/``scheduler`` (`build_library`)."""
    options = {**SETTINGS, **settings}
    key = library_key(model, options["coasting_steps"], options["coasting_levels"], options["seeds"], options["solver"])
    shipped = FOLDER / f"{model.name}.json"
    if not rebuild and shipped.exists():
        try:  # checked and re-verified; a shipped file that fails is passed over, never rewritten
            library = PrimitiveLibrary.load(model, shipped)
            if library.key == key:
                if progress:
                    print(f"primitive library: loaded {shipped} ({library})", file=sys.stderr)
                return library
        except ValueError:
            pass
    folder = cache_folder()
    try:  # before a build of minutes, not after it
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ValueError(
            f"DGMC_CACHE_DIR: cannot keep primitive libraries in {str(folder)[:80]!r} "
            f"({error.strerror or type(error).__name__})"
        ) from None
    path = results.check_output_path(folder / f"{model.name}-{key[:16]}.json", "the library cache")
    return build_library(
        model, path, progress=progress, rebuild=rebuild, workers=workers, scheduler=scheduler, **options
    )


def main(argv=None):
    import argparse

    from dgmc_drake.planning.models import CarModel, HelicopterModel, PointMassModel

    models = {"point_mass": PointMassModel, "car": CarModel, "helicopter": HelicopterModel}
    parser = argparse.ArgumentParser(
        prog="python -m dgmc_drake.planning.libraries", description="rebuild the shipped primitive libraries"
    )
    parser.add_argument(
        "names", nargs="*", metavar="NAME", help=f"libraries to rebuild (default all: {', '.join(models)})"
    )
    parser.add_argument("--workers", type=int, default=1, help="processes for the maneuver solves (default 1: serial)")
    parser.add_argument("--scheduler", default=None, metavar="local|ADDRESS", help="run the solves on Dask")
    options = parser.parse_args(argv)
    for name in options.names:
        if name not in models:
            parser.error(f"unknown library {name!r}; known: {', '.join(models)}")
    for name in options.names or list(models):
        model = models[name]()
        library = build_library(
            model,
            FOLDER / f"{model.name}.json",
            rebuild=True,
            workers=options.workers,
            scheduler=options.scheduler,
            **SETTINGS,
        )
        print(
            f"{FOLDER / (model.name + '.json')}: {library}, built in {library.build_time_s:.0f} s; "
            f"failed: {library.failed}"
        )


if __name__ == "__main__":
    main()
