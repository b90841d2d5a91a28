"""Motion primitives and their library (thesis Sec. 4.3.1, 4.4.2).

A `Primitive` is a short motion of the vehicle from the reference state of one trim (`models.Trim`) to
the G'-orbit of another's: its states x_0..x_K are the vehicle integrator's own steps under its controls
u_0..u_{K−1} (re-simulated here, never taken from an optimiser's variables), so a sequence of
primitives placed end to end is a trajectory of the discrete dynamics. Its displacement d ∈ G' places
the end: x_K = d · (end trim's reference state), to the compatibility tolerance ``compatibility``
recorded per primitive (the attitude and velocity miss).

- Trim primitives α(τ): the trim's constant controls for coasting times τ ∈ {τ_min · 2^i, i = 0..c−1}
  (Sec. 4.4.2): n_min · 2^i steps of h.
- Maneuvers π: the best (least effort) of ``seeds`` seeded DMOC solves from one trim to another
  (`PlanningModel.solve_maneuver`); a maneuver whose every seed fails is left out and reported.

A primitive α can follow β when β ends in the trim α starts from (compatibility, Sec. 4.3.1): the
library indexes them by start trim (`PrimitiveLibrary.starting`).

On disk (`save`/`load`): one JSON object (no pickle), written atomically, carrying ``key``: a SHA-256 of
the model's parameters (vehicle parameters, trims, maneuvers, coasting times, seeds, solver) and the
format version. `build_library(model, path=...)` loads the file when its key matches and rebuilds it
otherwise (a stale library is never used).
"""

import hashlib
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dgmc_drake import results
from dgmc_drake.lie import _checks

FORMAT = 1


@dataclass
class Primitive:
    """A motion primitive (module docstring). ``states`` (K+1, n) start at the start trim's reference;
    ``controls`` (K, m); ``displacement`` an element of G'; ``cost`` the effort Σ h |u|²."""

    name: str
    kind: str
    start: str
    end: str
    states: np.ndarray
    controls: np.ndarray
    h: float
    cost: float
    displacement: np.ndarray
    compatibility: float = 0.0
    info: dict = field(default_factory=dict)

    @property
    def duration(self):
        return len(self.controls) * self.h

    @property
    def steps(self):
        return len(self.controls)

    def to_json(self):
        return {"name": self.name, "kind": self.kind, "start": self.start, "end": self.end,
                "states": self.states.tolist(), "controls": self.controls.tolist(), "h": self.h, "cost": self.cost,
                "displacement": self.displacement.tolist(), "compatibility": self.compatibility, "info": self.info}

    @classmethod
    def from_json(cls, data):
        return cls(str(data["name"]), str(data["kind"]), str(data["start"]), str(data["end"]),
                   np.array(data["states"], dtype=float), np.array(data["controls"], dtype=float).reshape(-1, len(data["controls"][0]) if data["controls"] else 0),
                   float(data["h"]), float(data["cost"]), np.array(data["displacement"], dtype=float),
                   float(data.get("compatibility", 0.0)), dict(data.get("info", {})))


class PrimitiveLibrary:
    """Trims and primitives of one planning model.

    Attributes: ``model``, ``trims`` ({name: Trim}), ``primitives`` (list), ``key``, ``failed``
    (maneuvers no seed solved: [(start, end, statuses)]), ``build_time_s``.
    """

    def __init__(self, model, primitives, key, failed=(), build_time_s=0.0, settings=None):
        self.model = model
        self.settings = dict(settings or {})
        self.trims = {t.name: t for t in model.trims()}
        self.primitives = list(primitives)
        self.key = key
        self.failed = list(failed)
        self.build_time_s = float(build_time_s)
        self.starting = {name: [] for name in self.trims}
        for index, p in enumerate(self.primitives):
            if p.start not in self.trims or p.end not in self.trims:
                raise ValueError(f"primitive {p.name!r} joins unknown trims {p.start!r} → {p.end!r}")
            self.starting[p.start].append(index)
        self._stop_tables = {}

    def __len__(self):
        return len(self.primitives)

    def __repr__(self):
        kinds = {k: sum(p.kind == k for p in self.primitives) for k in ("trim", "maneuver")}
        return f"PrimitiveLibrary({self.model.name}: {len(self.trims)} trims, {kinds['trim']} trim primitives, {kinds['maneuver']} maneuvers)"

    def compatible(self, first, second):
        """Whether primitive ``second`` can follow ``first`` (indices or primitives): first ends in the
        trim second starts from."""
        a = self.primitives[first] if isinstance(first, (int, np.integer)) else first
        b = self.primitives[second] if isinstance(second, (int, np.integer)) else second
        return a.end == b.start

    def max_speed(self):
        """The largest distance per unit time any primitive moves between consecutive steps (m/s)."""
        best = 0.0
        for p in self.primitives:
            positions = self.model.position(self.model.configuration(p.states))
            steps = np.linalg.norm(np.diff(positions, axis=0), axis=1)
            if len(steps):
                best = max(best, float(steps.max() / p.h))
        return best

    def min_cost_rate(self):
        """The smallest cost per unit time of any primitive (its effort / duration)."""
        return min(p.cost / p.duration for p in self.primitives if p.duration > 0)

    def stopping(self, goal_trims):
        """{trim: (primitive indices, total displacement, cost)}: for each trim the least-cost sequence
        of maneuvers ending in one of ``goal_trims`` (Dijkstra backwards over maneuvers; trim primitives
        do not help stopping). Trims that cannot stop are absent."""
        key = tuple(sorted(goal_trims))
        if key in self._stop_tables:
            return self._stop_tables[key]
        import heapq

        table = {name: ([], self.model.element(np.zeros(self.model.dimension)), 0.0) for name in key}
        queue = [(0.0, name) for name in key]
        done = set()
        while queue:
            cost, name = heapq.heappop(queue)
            if name in done:
                continue
            done.add(name)
            sequence, displacement, _ = table[name]
            for index, p in enumerate(self.primitives):
                if p.kind != "maneuver" or p.end != name or p.start in done:
                    continue
                total = cost + p.cost
                if p.start not in table or total < table[p.start][2]:
                    table[p.start] = ([index] + sequence, p.displacement @ displacement, total)
                    heapq.heappush(queue, (total, p.start))
        self._stop_tables[key] = table
        return table

    # ------------------------------------------------------------------ disk
    def to_json(self):
        return {"format": FORMAT, "key": self.key, "model": {**self.model.parameters(), "library": self.settings},
                "build_time_s": self.build_time_s,
                "failed": [list(f) for f in self.failed], "primitives": [p.to_json() for p in self.primitives]}

    def save(self, path):
        """Writes the library as compact JSON, atomically."""
        results.write_text_atomic(path, json.dumps(results.to_jsonable(self.to_json()), separators=(",", ":"), allow_nan=False) + "\n")

    @classmethod
    def load(cls, model, path):
        """Reads a library saved for ``model``; a `ValueError` when the file's key is not the model's (a
        stale or foreign library) or the file is not a library."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as error:
            raise ValueError(f"{path}: not a readable primitive library: {error}") from None
        if not isinstance(data, dict) or data.get("format") != FORMAT or "primitives" not in data:
            raise ValueError(f"{path}: not a primitive library of format {FORMAT}")
        expected = library_key(model, *_stored_settings(data))
        if data.get("key") != expected:
            raise ValueError(f"{path}: library key {data.get('key')!r} does not match the model's {expected!r} (stale library)")
        return cls(model, [Primitive.from_json(p) for p in data["primitives"]], data["key"],
                   [tuple(f) for f in data.get("failed", [])], data.get("build_time_s", 0.0), data["model"].get("library"))


def _stored_settings(data):
    settings = data["model"].get("library", {})
    return settings.get("coasting_steps", 1), settings.get("coasting_levels", 1), settings.get("seeds", 1), settings.get("solver", "snopt")


def library_key(model, coasting_steps, coasting_levels, seeds, solver):
    """The SHA-256 that ties a library file to its model and build settings."""
    description = {"format": FORMAT, "model": model.parameters(),
                   "trims": [[t.name, np.round(t.state, 12).tolist(), np.round(t.controls, 12).tolist()] for t in model.trims()],
                   "maneuvers": [[m.start, m.end, m.duration] for m in model.maneuvers()],
                   "library": {"coasting_steps": coasting_steps, "coasting_levels": coasting_levels, "seeds": seeds, "solver": solver}}
    text = json.dumps(results.to_jsonable(description), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _displacement(model, trim, end_state):
    """(d ∈ G', miss): d places ``trim``'s reference at the end state; miss = the largest entry-wise
    difference between d·reference and the end state."""
    d = model.project(model.configuration(end_state) @ np.linalg.inv(model.configuration(trim.state)))
    miss = np.abs(model.place(d, trim.state) - end_state)
    miss[list(model.cyclic_indices)] = 0.0
    return d, float(miss.max())


def trim_primitive(model, trim, steps, name=None):
    """The trim primitive of ``trim`` over ``steps`` steps: re-simulated, with its displacement."""
    controls = np.tile(trim.controls, (steps, 1))
    states = model.simulate(trim.state, controls)
    d, miss = _displacement(model, trim, states[-1])
    return Primitive(name or f"{trim.name}*{steps}", "trim", trim.name, trim.name, states, controls, model.h,
                     model.effort(controls), d, miss)


def maneuver_primitive(model, trims, maneuver, controls, info):
    start, end = trims[maneuver.start], trims[maneuver.end]
    states = model.simulate(start.state, controls)
    d, miss = _displacement(model, end, states[-1])
    return Primitive(f"{maneuver.start}->{maneuver.end}", "maneuver", maneuver.start, maneuver.end, states,
                     np.asarray(controls, float), model.h, model.effort(controls), d, miss, info)


def solve_maneuver_seed(task):
    """One seeded maneuver solve, the unit of a parallel library build (`dgmc_drake.batch`): ``task`` is
    (model, start Trim, end Trim, duration, seed, solver); returns {"controls", "success", "status"},
    a solver error being that seed's failure."""
    model, start, end, duration, seed, solver = task
    try:
        controls, success, status = model.solve_maneuver(start, end, duration, seed, solver)
    except Exception as error:  # a solver error in one seed is that seed's failure
        return {"controls": None, "success": False, "status": f"{type(error).__name__}: {error}"}
    return {"controls": None if controls is None else np.asarray(controls, float), "success": bool(success),
            "status": str(status)}


def build_library(model, path=None, *, coasting_steps=2, coasting_levels=5, seeds=3, solver="snopt",
                  compatibility_tolerance=1e-5, progress=True, rebuild=False, workers=1, scheduler=None):
    """The `PrimitiveLibrary` of a planning model (module docstring).

    Args:
        model: a `PlanningModel`.
        path: a JSON file: loaded when its key matches, else built and written there (atomically).
        coasting_steps: n_min, the shortest trim primitive in steps (τ_min = n_min h).
        coasting_levels: c: coasting times τ_min · 2^i for i < c.
        seeds: seeded DMOC solves per maneuver (seed 0 is the unperturbed guess); the least-effort
            success whose re-simulated end meets the target trim within ``compatibility_tolerance`` is kept.
        solver: "snopt" or "ipopt".
        progress: print one line per maneuver (to stderr); in parallel, the batch layer's progress bar.
        rebuild: ignore an existing file.
        workers, scheduler: where the (maneuver, seed) solves run. ``workers=1`` and no scheduler: one
            after another in this process. Otherwise each is one run of `dgmc_drake.batch.run_batch`: a
            local pool of ``workers`` processes (None: one per core), or Dask (``scheduler="local"`` or
            an address). The model is pickled to the workers (a vehicle is rebuilt there from its
            parameters). The library is the same either way: each solve is deterministic.
    """
    coasting_steps = _checks.positive_integer(coasting_steps, "coasting_steps")
    coasting_levels = _checks.positive_integer(coasting_levels, "coasting_levels")
    seeds = _checks.positive_integer(seeds, "seeds")
    if workers is not None:
        workers = _checks.positive_integer(workers, "workers")
    key = library_key(model, coasting_steps, coasting_levels, seeds, solver)
    if path is not None and not rebuild and Path(path).exists():
        try:
            library = PrimitiveLibrary.load(model, path)
            if progress:
                print(f"primitive library: loaded {path} ({library})", file=sys.stderr)
            return library
        except ValueError as error:
            if progress:
                print(f"primitive library: rebuilding ({error})", file=sys.stderr)
    started = time.perf_counter()
    trims = {t.name: t for t in model.trims()}
    primitives = []
    for trim in trims.values():
        for i in range(coasting_levels):
            steps = coasting_steps * 2 ** i
            p = trim_primitive(model, trim, steps)
            if p.compatibility > compatibility_tolerance:
                raise RuntimeError(f"trim {trim.name!r} is not steady under the vehicle's integrator: after {steps} steps "
                                   f"its state is {p.compatibility:.3g} off its G'-orbit")
            primitives.append(p)
    maneuvers = model.maneuvers()
    tasks = [(model, trims[m.start], trims[m.end], m.duration, seed, solver) for m in maneuvers for seed in range(seeds)]
    failed = []

    def choose(count, maneuver, outcomes, seconds):
        """Keeps the least-effort seed whose re-simulated end meets the target trim."""
        best, statuses = None, []
        for seed, outcome in enumerate(outcomes):
            statuses.append(outcome["status"])
            if not outcome["success"]:
                continue
            p = maneuver_primitive(model, trims, maneuver, outcome["controls"], {"seed": seed, "status": outcome["status"]})
            if p.compatibility > compatibility_tolerance:
                statuses[-1] = f"{outcome['status']}; re-simulated end {p.compatibility:.3g} off the target trim"
                continue
            if best is None or p.cost < best.cost:
                best = p
        if best is None:
            failed.append((maneuver.start, maneuver.end, "; ".join(statuses)))
        else:
            best.info["seeds"] = statuses
            primitives.append(best)
        if progress:
            verdict = f"cost {best.cost:.4g} (seed {best.info['seed']})" if best else "FAILED"
            took = "" if seconds is None else f", {seconds:.1f} s"
            print(f"primitive library: [{count}/{len(maneuvers)}] {maneuver.start} -> {maneuver.end}: {verdict}{took}",
                  file=sys.stderr)

    if workers == 1 and scheduler is None:
        for count, maneuver in enumerate(maneuvers, 1):
            t0 = time.perf_counter()
            outcomes = [solve_maneuver_seed(task) for task in tasks[(count - 1) * seeds: count * seeds]]
            choose(count, maneuver, outcomes, time.perf_counter() - t0)
    else:
        from dgmc_drake import batch

        records = batch.run_batch(solve_maneuver_seed, tasks, keys=[f"{t[1].name}->{t[2].name}/seed={t[4]}" for t in tasks],
                                  name=f"primitive-library/{model.name}", workers=workers, scheduler=scheduler,
                                  progress=progress)
        outcomes = []
        for record in records:
            if record["status"] == "ok":
                result = record["result"]
                controls = result["controls"]
                outcomes.append({**result, "controls": None if controls is None else np.asarray(controls, float)})
            else:
                outcomes.append({"controls": None, "success": False,
                                 "status": f"{record['status']}: {(record['error'] or {}).get('message', '')}"})
        for count, maneuver in enumerate(maneuvers, 1):
            choose(count, maneuver, outcomes[(count - 1) * seeds: count * seeds], None)
    settings = {"coasting_steps": coasting_steps, "coasting_levels": coasting_levels, "seeds": seeds, "solver": solver}
    library = PrimitiveLibrary(model, primitives, key, failed, time.perf_counter() - started, settings)
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        library.save(path)
    return library
