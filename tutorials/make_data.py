"""Regenerates the stored solutions in ``tutorials/data/`` that tutorial 4's short run starts from:

    python -m dgmc_drake.tutorials.make_data [canyon] [tunnel] [canyon_homotopy]     (default: all)

- ``canyon.json``: the result file of ``dgmc run helicopter-canyon`` (N = 30, SNOPT; about 40 s);
- ``canyon_homotopy.json``: the result file of ``dgmc run helicopter-canyon --homotopy`` (about 80 s),
  every accepted stage with its trajectory (`Stage.record` and the trajectory): tutorial 4 replays it,
  and a test re-solves its last stage from the one before;
- ``tunnel_homotopy.json``: the stages of ``car-tunnel --homotopy`` (N = 40, SNOPT; about 20 s): for
  each stage its λ, the solver's verdict and figures, and the controls, from which the car's integrator
  rebuilds the states.

The short run re-solves from these and re-checks them against the code of the day, so a change to the
helicopter, the car, the scenes or the problems that moves the optima makes tutorial 4 fail until this
is re-run.
"""

import os
import sys
from pathlib import Path

DATA = Path(__file__).resolve().parent / "data"
CANYON = DATA / "canyon.json"
CANYON_HOMOTOPY = DATA / "canyon_homotopy.json"
TUNNEL = DATA / "tunnel_homotopy.json"
NAMES = ("canyon", "tunnel", "canyon_homotopy")
TUNNEL_SETTINGS = {"scene": "tunnel", "N": 40, "duration": 12.0, "safety_distance": 0.1}


def tunnel_chain(progress=None):
    """(scene, world, car, start, problem, constraints, chain): ``car-tunnel --homotopy``'s chain
    (`solve_by_continuation` over `car_tunnel.growing_obstacles`), with its clearance constraints
    pointed back at the real scene afterwards."""
    from dgmc_drake.geometry import SceneWorld, load_scene
    from dgmc_drake.homotopy import solve_by_continuation
    from dgmc_drake.programs import car_tunnel

    settings = TUNNEL_SETTINGS
    scene = load_scene(settings["scene"])
    world = SceneWorld(scene)
    car, start, problem, constraints, guess = car_tunnel.pose_problem(
        scene, world, settings["N"], settings["duration"], settings["safety_distance"]
    )
    chain = solve_by_continuation(
        problem,
        car_tunnel.growing_obstacles(scene, constraints),
        "snopt",
        initial_guess=guess,
        progress=progress,
        **car_tunnel.HOMOTOPY,
    )
    constraints.set_world(world)
    return scene, world, car, start, problem, constraints, chain


def chain_record(chain):
    """The JSON record of a chain: the settings and, per stage, λ, verdict, figures and controls."""
    return {
        **TUNNEL_SETTINGS,
        "program": "car-tunnel --homotopy",
        "stages": [
            {**s.record(), "cost": s.solution.cost, "controls": s.solution.trajectory.controls} for s in chain.stages
        ],
    }


def main(argv=None):
    from dgmc_drake import results
    from dgmc_drake.cli import main as dgmc

    names = list(sys.argv[1:] if argv is None else argv) or list(NAMES)
    for name in names:
        if name not in NAMES:
            sys.exit(f"make_data: unknown data file {name!r}; known: {', '.join(NAMES)}")
    DATA.mkdir(exist_ok=True)

    def store(path, *arguments):
        """Runs a program into a scratch file and moves it over ``path`` only when the run succeeded."""
        scratch = path.with_name(f".{path.name}.new")
        try:
            if dgmc(["run", *arguments, "--out", str(scratch)]) != 0:
                sys.exit(f"make_data: {' '.join(arguments)} did not succeed; {path.name} is left as it was")
            os.replace(scratch, path)
            print(f"wrote {path}")
        finally:
            scratch.unlink(missing_ok=True)

    if "canyon" in names:
        store(CANYON, "helicopter-canyon")
    if "tunnel" in names:
        *_, chain = tunnel_chain(
            progress=lambda s: print(f"  λ = {s.lam:.4g}: {'ok' if s.success else 'failed'}, {s.iterations} iterations")
        )
        results.write_json_atomic(TUNNEL, chain_record(chain))
        print(f"wrote {TUNNEL}")
    if "canyon_homotopy" in names:
        store(CANYON_HOMOTOPY, "helicopter-canyon", "--homotopy")


if __name__ == "__main__":
    main()
