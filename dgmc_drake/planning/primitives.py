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

A loaded file is not trusted: `PrimitiveLibrary.load` reads it with `dgmc_drake.results.read_json`
(size, depth and JSON checks), checks every field's type, shape, finiteness and sign
(`Primitive.from_json` with the model), that the primitives are exactly the library the settings
describe (each trim's coasting primitives, each maneuver once unless listed as failed), and
re-verifies each primitive: its controls are re-simulated from its start trim's reference state
with the model's integrator (`model.simulate`), its cost recomputed (`model.effort`), its
displacement and compatibility recomputed, and the stored values must agree to `VERIFY_TOLERANCE`
(relative; the file stores doubles to full precision, so on the building machine they agree to
rounding). The library then holds the recomputed values. Any mismatch is a `ValueError` naming the
file, the primitive and the field. The verification of one file's contents is remembered for the
rest of the process, so loading it again costs only the reading.
"""

import hashlib
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dgmc_drake import checks, limits, results

FORMAT = 1
KINDS = ("trim", "maneuver")
COMPATIBILITY_TOLERANCE = 1e-5
"""The largest miss (`Primitive.compatibility`) of a primitive's end from its end trim's orbit that a
build keeps (`build_library`'s default) and a load accepts."""
VERIFY_TOLERANCE = 1e-8
"""How far (relative, |stored − recomputed| ≤ tol · (1 + |recomputed|)) a loaded primitive's states,
cost and displacement may be from their re-simulation: far above rounding (the file holds full
doubles), far below any change that matters to a plan."""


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
        return {
            "name": self.name,
            "kind": self.kind,
            "start": self.start,
            "end": self.end,
            "states": self.states.tolist(),
            "controls": self.controls.tolist(),
            "h": self.h,
            "cost": self.cost,
            "displacement": self.displacement.tolist(),
            "compatibility": self.compatibility,
            "info": self.info,
        }

    @classmethod
    def from_json(cls, data, model=None, where="primitive"):
        """The primitive of a JSON object (`to_json`), every field checked: a `ValueError` naming
        ``where`` and the field when one is missing or of the wrong type, shape or sign. With a
        ``model``, the trims must be the model's, the states (K+1)×n and the controls K×m of its
        vehicle, the displacement its group's element and h its time step. Nothing is re-simulated
        here (`PrimitiveLibrary.load` does that)."""
        if not isinstance(data, dict):
            raise ValueError(f"{where}: expected an object, found {results.json_type(data)}")
        name, kind, start, end = (_text(data, key, where) for key in ("name", "kind", "start", "end"))
        if kind not in KINDS:
            raise ValueError(f"{where}.kind: expected one of {list(KINDS)}")
        trims = {t.name: t for t in model.trims()} if model is not None else None
        if trims is not None:
            for key, trim in (("start", start), ("end", end)):
                if trim not in trims:
                    raise ValueError(f"{where}.{key}: not a trim of the {model.name} model")
        n = m = None
        if trims is not None:
            n, m = len(trims[start].state), len(trims[start].controls)
        controls = _matrix(data, "controls", where, columns=m)
        if len(controls) == 0:
            raise ValueError(f"{where}.controls: expected at least one step, found none")
        states = _matrix(data, "states", where, rows=len(controls) + 1, columns=n)
        h = _scalar(data, "h", where, positive=True)
        if model is not None and abs(h - model.h) > 1e-12 * model.h:
            raise ValueError(f"{where}.h: expected the model's time step {model.h:g}")
        cost = _scalar(data, "cost", where)
        size = model.element(np.zeros(model.dimension)).shape[0] if model is not None else None
        displacement = _matrix(data, "displacement", where, rows=size, columns=size)
        if displacement.shape[0] != displacement.shape[1]:
            raise ValueError(f"{where}.displacement: expected a square matrix, found shape {displacement.shape}")
        compatibility = _scalar(data, "compatibility", where, default=0.0)
        info = data.get("info", {})
        if not isinstance(info, dict):
            raise ValueError(f"{where}.info: expected an object, found {results.json_type(info)}")
        return cls(name, kind, start, end, states, controls, h, cost, displacement, compatibility, dict(info))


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
        return (
            f"PrimitiveLibrary({self.model.name}: {len(self.trims)} trims, {kinds['trim']} trim primitives, "
            f"{kinds['maneuver']} maneuvers)"
        )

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
        return {
            "format": FORMAT,
            "key": self.key,
            "model": {**self.model.parameters(), "library": self.settings},
            "build_time_s": self.build_time_s,
            "failed": [list(f) for f in self.failed],
            "primitives": [p.to_json() for p in self.primitives],
        }

    def save(self, path):
        """Writes the library as compact JSON, atomically."""
        results.write_text_atomic(
            path, json.dumps(results.to_jsonable(self.to_json()), separators=(",", ":"), allow_nan=False) + "\n"
        )

    @classmethod
    def load(cls, model, path):
        """Reads a library saved for ``model``, checked and re-verified (module docstring); a
        `ValueError` (`dgmc_drake.results.FileError`) naming the file and the field when the file is
        not a library, its key is not the model's (a stale or foreign library) or its contents do not
        hold."""
        path = Path(path)
        data = results.read_json(path, "primitive library")
        try:
            return cls._from_data(model, data)
        except ValueError as error:
            raise results.FileError(f"{path}: {error}") from None

    @classmethod
    def _from_data(cls, model, data):
        if not isinstance(data, dict) or data.get("format") != FORMAT or not isinstance(data.get("primitives"), list):
            raise ValueError(f"not a primitive library of format {FORMAT}")
        settings = _stored_settings(data)
        expected = library_key(model, *settings)
        if data.get("key") != expected:
            raise ValueError(f"the library key does not match the model's {expected!r} (stale library)")
        failed = data.get("failed", [])
        if not isinstance(failed, list) or not all(
            isinstance(f, list) and len(f) == 3 and all(isinstance(x, str) for x in f) for f in failed
        ):
            raise ValueError("failed: expected a list of [start, end, statuses] strings")
        build_time_s = _scalar(data, "build_time_s", "library", default=0.0)
        primitives = [Primitive.from_json(p, model, f"primitives[{i}]") for i, p in enumerate(data["primitives"])]
        _check_composition(model, primitives, [tuple(f) for f in failed], settings)
        digest = hashlib.sha256(json.dumps([expected, data["primitives"]], sort_keys=True).encode()).hexdigest()
        if digest not in _VERIFIED:
            trims = {t.name: t for t in model.trims()}
            _VERIFIED[digest] = [_verified(model, trims, p, f"primitives[{i}]") for i, p in enumerate(primitives)]
            while len(_VERIFIED) > 16:
                _VERIFIED.pop(next(iter(_VERIFIED)))
        primitives = [_copy(p, info) for p, info in zip(_VERIFIED[digest], (p.info for p in primitives))]
        library = data["model"].get("library")
        return cls(model, primitives, data["key"], [tuple(f) for f in failed], build_time_s, library)


_VERIFIED = {}
"""{SHA-256 of a library's key and primitives: its re-verified primitives}, for repeated loads."""


def _text(data, key, where):
    if key not in data:
        raise ValueError(f"{where}.{key}: missing")
    value = data[key]
    if not isinstance(value, str) or not value:
        raise ValueError(f"{where}.{key}: expected a non-empty string, found {results.json_type(value)}")
    return value


def _scalar(data, key, where, positive=False, default=None):
    """A finite, non-negative (``positive``: positive) number field of ``data``."""
    if key not in data:
        if default is not None:
            return default
        raise ValueError(f"{where}.{key}: missing")
    value = data[key]
    if not results.is_number(value) or not math.isfinite(value):
        raise ValueError(f"{where}.{key}: expected a finite number, found {results.json_type(value)}")
    if value < 0 or (positive and value == 0):
        raise ValueError(f"{where}.{key}: must be {'positive' if positive else 'non-negative'}")
    return float(value)


def _matrix(data, key, where, rows=None, columns=None):
    """A 2-D array field of finite numbers of magnitude at most `limits.MAX_MAGNITUDE`, of the given
    rows and columns (when not None)."""
    if key not in data:
        raise ValueError(f"{where}.{key}: missing")
    shape = results.array_shape(data[key], 2)
    if isinstance(shape, str) or len(shape) != 2:
        found = shape if isinstance(shape, str) else f"{len(shape)} dimensions"
        raise ValueError(f"{where}.{key}: expected a matrix of finite numbers, found {found}")
    if (rows is not None and shape[0] != rows) or (columns is not None and shape[1] != columns):
        raise ValueError(
            f"{where}.{key}: expected shape ({rows if rows is not None else 'any'}, "
            f"{columns if columns is not None else 'any'}), found {shape}"
        )
    array = np.array(data[key], dtype=float).reshape(shape)
    if array.size and np.abs(array).max() > limits.MAX_MAGNITUDE:
        raise ValueError(f"{where}.{key}: an entry exceeds the limit of {limits.MAX_MAGNITUDE:g} in magnitude")
    return array


def _stored_settings(data):
    """(coasting_steps, coasting_levels, seeds, solver) of a library file, checked."""
    model = data.get("model")
    settings = model.get("library", {}) if isinstance(model, dict) else None
    if not isinstance(settings, dict):
        raise ValueError("model.library: expected an object of build settings")
    values = []
    for key, default in (("coasting_steps", 1), ("coasting_levels", 1), ("seeds", 1)):
        value = settings.get(key, default)
        if not isinstance(value, int) or isinstance(value, bool) or not 1 <= value <= 64:
            raise ValueError(f"model.library.{key}: expected an integer from 1 to 64")
        values.append(value)
    solver = settings.get("solver", "snopt")
    if not isinstance(solver, str):
        raise ValueError("model.library.solver: expected a string")
    return (*values, solver)


def _check_composition(model, primitives, failed, settings):
    """The primitives are those ``settings`` build: every trim's coasting primitives of n_min 2^i
    steps, and each maneuver of the model once unless listed in ``failed``."""
    coasting_steps, coasting_levels = settings[0], settings[1]
    expected = {
        f"{t.name}*{coasting_steps * 2**i}": ("trim", t.name, t.name, coasting_steps * 2**i)
        for t in model.trims()
        for i in range(coasting_levels)
    }
    maneuvers = {f"{m.start}->{m.end}": ("maneuver", m.start, m.end) for m in model.maneuvers()}
    seen = set()
    for index, p in enumerate(primitives):
        where = f"primitives[{index}]"
        if p.name in seen:
            raise ValueError(f"{where}.name: a second primitive of that name")
        seen.add(p.name)
        if p.kind == "trim":
            if expected.get(p.name) != (p.kind, p.start, p.end, p.steps):
                raise ValueError(
                    f"{where}: not one of the coasting primitives the library's settings build "
                    f"(name, trims and steps must match)"
                )
        elif maneuvers.get(p.name) != (p.kind, p.start, p.end):
            raise ValueError(f"{where}: not one of the model's maneuvers (name and trims must match)")
    lacking = [name for name in expected if name not in seen]
    given_up = {f"{start}->{end}" for start, end, _ in failed}
    lacking += [name for name in maneuvers if name not in seen and name not in given_up]
    if lacking:
        raise ValueError(f"primitives: lacks {len(lacking)} of the library's primitives, e.g. {lacking[0]!r}")
    if not given_up <= set(maneuvers) or given_up & seen:
        raise ValueError("failed: lists a maneuver the model does not have or the library holds")


def _close(stored, recomputed, tolerance=VERIFY_TOLERANCE):
    stored, recomputed = np.asarray(stored, float), np.asarray(recomputed, float)
    return stored.shape == recomputed.shape and bool(
        np.all(np.abs(stored - recomputed) <= tolerance * (1 + np.abs(recomputed)))
    )


def _verified(model, trims, p, where):
    """The primitive ``p`` recomputed from its controls (module docstring); a `ValueError` naming
    ``where`` and the field when the stored values do not match."""
    start, end = trims[p.start], trims[p.end]
    if p.kind == "trim" and not _close(p.controls, np.tile(start.controls, (p.steps, 1))):
        raise ValueError(f"{where}.controls: a trim primitive's controls must be its trim's")
    if not _close(p.states[0], start.state):
        raise ValueError(f"{where}.states: the first state is not the start trim's reference state")
    try:
        with np.errstate(all="ignore"):
            states = np.asarray(model.simulate(start.state, p.controls), dtype=float)
    except Exception as error:  # an integrator that cannot take these controls: the file is wrong
        raise ValueError(f"{where}.controls: the re-simulation failed ({type(error).__name__})") from None
    if states.shape != p.states.shape or not np.all(np.isfinite(states)):
        raise ValueError(f"{where}.controls: the re-simulation does not give finite states")
    if not _close(p.states, states):
        raise ValueError(f"{where}.states: not the re-simulation of its controls (beyond {VERIFY_TOLERANCE:g})")
    cost = model.effort(p.controls)
    if not _close(p.cost, cost):
        raise ValueError(f"{where}.cost: not the effort of its controls (beyond {VERIFY_TOLERANCE:g})")
    d, miss = _displacement(model, end, states[-1])
    if not _close(p.displacement, d):
        raise ValueError(f"{where}.displacement: not where its re-simulated end lies (beyond {VERIFY_TOLERANCE:g})")
    if miss > COMPATIBILITY_TOLERANCE:
        raise ValueError(
            f"{where}: its re-simulated end is off the end trim's orbit by more than {COMPATIBILITY_TOLERANCE:g}"
        )
    if abs(p.compatibility - miss) > VERIFY_TOLERANCE:
        raise ValueError(f"{where}.compatibility: not the miss of its re-simulated end")
    return Primitive(p.name, p.kind, p.start, p.end, states, np.array(p.controls), model.h, cost, d, miss, {})


def _copy(p, info):
    """A fresh copy of a verified primitive with the file's ``info``."""
    return Primitive(
        p.name,
        p.kind,
        p.start,
        p.end,
        p.states.copy(),
        p.controls.copy(),
        p.h,
        p.cost,
        p.displacement.copy(),
        p.compatibility,
        dict(info),
    )


def library_key(model, coasting_steps, coasting_levels, seeds, solver):
    """The SHA-256 that ties a library file to its model and build settings."""
    description = {
        "format": FORMAT,
        "model": model.parameters(),
        "trims": [[t.name, np.round(t.state, 12).tolist(), np.round(t.controls, 12).tolist()] for t in model.trims()],
        "maneuvers": [[m.start, m.end, m.duration] for m in model.maneuvers()],
        "library": {
            "coasting_steps": coasting_steps,
            "coasting_levels": coasting_levels,
            "seeds": seeds,
            "solver": solver,
        },
    }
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
    return Primitive(
        name or f"{trim.name}*{steps}",
        "trim",
        trim.name,
        trim.name,
        states,
        controls,
        model.h,
        model.effort(controls),
        d,
        miss,
    )


def maneuver_primitive(model, trims, maneuver, controls, info):
    start, end = trims[maneuver.start], trims[maneuver.end]
    states = model.simulate(start.state, controls)
    d, miss = _displacement(model, end, states[-1])
    return Primitive(
        f"{maneuver.start}->{maneuver.end}",
        "maneuver",
        maneuver.start,
        maneuver.end,
        states,
        np.asarray(controls, float),
        model.h,
        model.effort(controls),
        d,
        miss,
        info,
    )


def solve_maneuver_seed(task):
    """One seeded maneuver solve, the unit of a parallel library build (`dgmc_drake.batch`): ``task`` is
    (model, start Trim, end Trim, duration, seed, solver); returns {"controls", "success", "status"},
    a solver error being that seed's failure."""
    model, start, end, duration, seed, solver = task
    try:
        controls, success, status = model.solve_maneuver(start, end, duration, seed, solver)
    except Exception as error:  # a solver error in one seed is that seed's failure
        return {"controls": None, "success": False, "status": f"{type(error).__name__}: {error}"}
    return {
        "controls": None if controls is None else np.asarray(controls, float),
        "success": bool(success),
        "status": str(status),
    }


def build_library(
    model,
    path=None,
    *,
    coasting_steps=2,
    coasting_levels=5,
    seeds=3,
    solver="snopt",
    compatibility_tolerance=COMPATIBILITY_TOLERANCE,
    progress=True,
    rebuild=False,
    workers=1,
    scheduler=None,
):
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
    coasting_steps = checks.positive_integer(coasting_steps, "coasting_steps")
    coasting_levels = checks.positive_integer(coasting_levels, "coasting_levels")
    seeds = checks.positive_integer(seeds, "seeds")
    if workers is not None:
        workers = checks.positive_integer(workers, "workers")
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
            steps = coasting_steps * 2**i
            p = trim_primitive(model, trim, steps)
            if p.compatibility > compatibility_tolerance:
                raise RuntimeError(
                    f"trim {trim.name!r} is not steady under the vehicle's integrator: after {steps} steps "
                    f"its state is {p.compatibility:.3g} off its G'-orbit"
                )
            primitives.append(p)
    maneuvers = model.maneuvers()
    tasks = [
        (model, trims[m.start], trims[m.end], m.duration, seed, solver) for m in maneuvers for seed in range(seeds)
    ]
    failed = []

    def choose(count, maneuver, outcomes, seconds):
        """Keeps the least-effort seed whose re-simulated end meets the target trim."""
        best, statuses = None, []
        for seed, outcome in enumerate(outcomes):
            statuses.append(outcome["status"])
            if not outcome["success"]:
                continue
            p = maneuver_primitive(
                model, trims, maneuver, outcome["controls"], {"seed": seed, "status": outcome["status"]}
            )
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
            print(
                f"primitive library: [{count}/{len(maneuvers)}] {maneuver.start} -> {maneuver.end}: {verdict}{took}",
                file=sys.stderr,
            )

    if workers == 1 and scheduler is None:
        for count, maneuver in enumerate(maneuvers, 1):
            t0 = time.perf_counter()
            outcomes = [solve_maneuver_seed(task) for task in tasks[(count - 1) * seeds : count * seeds]]
            choose(count, maneuver, outcomes, time.perf_counter() - t0)
    else:
        from dgmc_drake import batch

        records = batch.run_batch(
            solve_maneuver_seed,
            tasks,
            keys=[f"{t[1].name}->{t[2].name}/seed={t[4]}" for t in tasks],
            name=f"primitive-library/{model.name}",
            workers=workers,
            scheduler=scheduler,
            progress=progress,
        )
        outcomes = []
        for record in records:
            if record["status"] == "ok":
                result = record["result"]
                controls = result["controls"]
                outcomes.append({**result, "controls": None if controls is None else np.asarray(controls, float)})
            else:
                outcomes.append(
                    {
                        "controls": None,
                        "success": False,
                        "status": f"{record['status']}: {(record['error'] or {}).get('message', '')}",
                    }
                )
        for count, maneuver in enumerate(maneuvers, 1):
            choose(count, maneuver, outcomes[(count - 1) * seeds : count * seeds], None)
    settings = {"coasting_steps": coasting_steps, "coasting_levels": coasting_levels, "seeds": seeds, "solver": solver}
    library = PrimitiveLibrary(model, primitives, key, failed, time.perf_counter() - started, settings)
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        library.save(path)
    return library
