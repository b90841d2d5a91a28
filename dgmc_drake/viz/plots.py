"""Plots of a trajectory over time: configuration, body velocities, controls and control parameters
(the panels of the thesis' Fig. 2.7, 2.8 and 2.11), of a task's figure over time, and of benchmark
tables, as PNG.

    plot_trajectory(solution.trajectory, "boat.png", vehicle=boat)    # a DiscreteTrajectory
    plot_trajectory(read_result("canyon.json"), "canyon.png")          # or a result record
    plot_result(read_result("coverage.json"), "plots", "coverage")    # what `dgmc run NAME --plots DIR` writes
    plot_table(bench["table"], "budget_s",                            # a benchmark table against the budget
               [("covered area [m²]", [("median_area", "p25_area", "p75_area", "median")])], "coverage_bench.png")

Configurations are drawn at the nodes t_k; velocities ξ_k and controls c_k belong to the segments [t_k, t_{k+1})
and are drawn as steps held over them (the zero-order hold the vehicles apply); under the Galerkin rule
("force_rule": "galerkin") the controls are node values under a first-order hold and are drawn as lines through
them. For SE(2) the configuration is (θ, x, y); for SE(3) the position and the roll–pitch–yaw angles; for SO(3)
roll–pitch–yaw; for the point mass's R² and R³ (homogeneous matrices) the position. A record without controls (an
interpolation) has no controls panel. Uses matplotlib's object API (no pyplot state, no display needed). Every PNG
is written atomically (`save_png`).
"""

import io

import numpy as np

from dgmc_drake.results import write_bytes_atomic

_VELOCITY_NAMES = {
    "SO3": ("ω_x", "ω_y", "ω_z"),
    "SE2": ("ω", "v_x", "v_y"),
    "SE3": ("ω_x", "ω_y", "ω_z", "v_x", "v_y", "v_z"),
    "R2": ("v_x", "v_y"),
    "R3": ("v_x", "v_y", "v_z"),
}
_SHAPES = {"SO3": (3, 3), "SE2": (3, 3), "SE3": (4, 4), "R2": (3, 3), "R3": (4, 4)}


def _series(source, vehicle):
    """(group, time, g, xi, inputs, input names, parameters, parameter names) from either source."""
    if isinstance(source, dict):
        group = source.get("group")
        if group not in _SHAPES:
            raise ValueError(f"result record: group must be one of {sorted(_SHAPES)}, got {group!r}")
        time = np.asarray(source.get("time", []), dtype=float)
        g = np.asarray(source.get("configurations", []), dtype=float).reshape(-1, *_SHAPES[group])
        xi = np.asarray(source.get("velocities", []), dtype=float)
        inputs = np.asarray(source.get("controls", []), dtype=float)
        inputs = None if inputs.size == 0 else inputs
        parameters = source.get("control_parameters")
        parameters = None if parameters is None else np.asarray(parameters, dtype=float)
        names, parameter_names = source.get("control_names"), source.get("control_parameter_names")
        if vehicle is not None:
            split = set(vehicle.control_parameter_names)
            names = [n for n in vehicle.control_names if n not in split]
            parameter_names = list(vehicle.control_parameter_names)
    else:
        if vehicle is None:
            raise ValueError(
                "plot_trajectory: a DiscreteTrajectory needs its vehicle (vehicle=...) for the control names"
            )
        group = vehicle.group.name
        if group not in _SHAPES:
            raise ValueError(f"plot_trajectory: the vehicle's group must be one of {sorted(_SHAPES)}, got {group!r}")
        time, g, xi = np.asarray(source.time, float), np.asarray(source.g, float), np.asarray(source.xi, float)
        controls = np.asarray(source.controls, dtype=float)
        split = list(vehicle.control_parameter_names)
        columns = list(vehicle.control_names)
        names = [n for n in columns if n not in split]
        parameter_names = split
        inputs = controls[:, [columns.index(n) for n in names]]
        parameters = controls[:, [columns.index(n) for n in split]] if split else None
    if len(time) < 2 or g.shape[0] != len(time):
        raise ValueError(
            f"plot_trajectory: needs configurations at every one of ≥ 2 times, got {g.shape[0]} "
            f"configurations for {len(time)} times"
        )
    segments = len(time) - 1
    for label, array in (("velocities", xi), ("controls", inputs)):
        if array is None:
            continue
        if array.ndim != 2 or array.shape[0] not in (segments, segments + 1):
            raise ValueError(
                f"plot_trajectory: {label} must have one row per segment ({segments}), got shape {array.shape}"
            )
    if not np.all(np.isfinite(time)) or np.any(np.diff(time) <= 0):
        raise ValueError("plot_trajectory: time must be finite and increasing")
    if inputs is not None:
        names = names or [f"u_{i + 1}" for i in range(inputs.shape[1])]
    if parameters is not None and parameters.size:
        parameter_names = parameter_names or [f"φ_{i + 1}" for i in range(parameters.shape[1])]
    else:
        parameters, parameter_names = None, []
    return group, time, g, xi, inputs, names, parameters, parameter_names


def _attitude(R):
    from pydrake.math import RollPitchYaw, RotationMatrix

    return np.array([RollPitchYaw(RotationMatrix(r)).vector() for r in R])


def _held(axis, time, values, names):
    """Per-segment values as steps over [t_k, t_{k+1}) (columns beyond ``names`` get generic names)."""
    rows = values[: len(time) - 1]
    names = list(names)[: rows.shape[1]] + [f"#{i + 1}" for i in range(len(names), rows.shape[1])]
    for column, name in enumerate(names):
        axis.step(time, np.append(rows[:, column], rows[-1, column]), where="post", label=name)


def _interpolated(axis, time, values, names):
    """Node values joined by straight lines (the first-order hold of the Galerkin rule)."""
    names = list(names)[: values.shape[1]] + [f"#{i + 1}" for i in range(len(names), values.shape[1])]
    for column, name in enumerate(names):
        axis.plot(time, values[:, column], marker="o" if len(time) < 40 else None, markersize=3, label=name)


def plot_trajectory(trajectory_or_result, path=None, vehicle=None, title=None):
    """Plots a `DiscreteTrajectory` (with its ``vehicle``) or a result record (a dict as written by
    ``--out``; the control names from ``vehicle`` if given, else the record's "control_names" and
    "control_parameter_names", else u_i and φ_i) and writes a PNG to ``path`` (atomically) if
    given. Returns the matplotlib `Figure`."""
    from matplotlib.figure import Figure

    group, time, g, xi, inputs, names, parameters, parameter_names = _series(trajectory_or_result, vehicle)
    source = trajectory_or_result
    rule = source.get("force_rule") if isinstance(source, dict) else getattr(source, "force_rule", None)
    node_hold = rule == "galerkin" and inputs is not None and len(inputs) == len(time)
    panels = ["configuration"] + (["attitude"] if group == "SE3" else []) + ["velocity"]
    panels += ["controls"] if inputs is not None else []
    if parameters is not None:
        panels.append("control parameters")
    figure = Figure(figsize=(8, 2.1 * len(panels)), layout="constrained")
    axes = figure.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    for axis, kind in zip(axes, panels):
        if kind == "configuration":
            if group == "SE2":
                axis.plot(time, np.arctan2(g[:, 1, 0], g[:, 0, 0]), label="θ [rad]")
                axis.plot(time, g[:, 0, 2], label="x [m]")
                axis.plot(time, g[:, 1, 2], label="y [m]")
            elif group in ("SE3", "R2", "R3"):
                for i, label in enumerate("xyz"[: g.shape[1] - 1]):
                    axis.plot(time, g[:, i, -1], label=f"{label} [m]")
            else:
                for i, label in enumerate(("roll", "pitch", "yaw")):
                    axis.plot(time, _attitude(g)[:, i], label=f"{label} [rad]")
            axis.set_ylabel("configuration")
        elif kind == "attitude":
            angles = _attitude(g[:, :3, :3])
            for i, label in enumerate(("roll", "pitch", "yaw")):
                axis.plot(time, angles[:, i], label=f"{label} [rad]")
            axis.set_ylabel("attitude")
        elif kind == "velocity":
            _held(axis, time, xi, _VELOCITY_NAMES[group])
            axis.set_ylabel("body velocity ξ")
        elif kind == "controls":
            (_interpolated if node_hold else _held)(axis, time, inputs, names)
            axis.set_ylabel("controls")
        else:
            (_interpolated if node_hold else _held)(axis, time, parameters, parameter_names)
            axis.set_ylabel("control\nparameters [rad]")
        axis.grid(True, alpha=0.3)
        axis.legend(loc="upper right", fontsize="small", ncols=3)
    axes[-1].set_xlabel("t [s]")
    if title:
        figure.suptitle(title)
    if path is not None:
        save_png(figure, path)
    return figure


def save_png(figure, path, dpi=100):
    """Writes a matplotlib figure to ``path`` as PNG, atomically (temporary file, then a rename)."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi)
    write_bytes_atomic(path, buffer.getvalue())
    return str(path)


def detection_over_time(tracks, particle_times, particle_positions, sensor_radius, until, interval=0.5):
    """The probability of detection over mission time, from the vehicles' paths alone (thesis Sec. 4.5.3):
    particle j counts as detected from the first measurement time 0, ``interval``, … ≤ ``until`` at
    which it lies within ``sensor_radius`` of some vehicle. ``tracks``: one (times, (K, 2) positions) per
    vehicle, held at its last position after its end; particles as `TargetParticles` (M, K, 2).
    Returns (measurement times, fraction detected by each, (M,) detected at ``until``)."""
    grid = np.arange(0.0, float(until) + 1e-9, float(interval))
    particle_times, particle_positions = np.asarray(particle_times, float), np.asarray(particle_positions, float)
    targets = np.stack(
        [
            np.column_stack([np.interp(grid, particle_times, p[:, 0]), np.interp(grid, particle_times, p[:, 1])])
            for p in particle_positions
        ]
    )  # (M, T, 2)
    seen = np.zeros(targets.shape[:2], bool)
    for times, positions in tracks:
        times, positions = np.asarray(times, float), np.asarray(positions, float)
        xy = np.column_stack([np.interp(grid, times, positions[:, 0]), np.interp(grid, times, positions[:, 1])])
        seen |= np.linalg.norm(targets - xy[None], axis=-1) <= sensor_radius
    detected = np.logical_or.accumulate(seen, axis=1)
    return grid, detected.mean(axis=0), detected[:, -1]


def _history_panels(record):
    """[(label, x, y)] of a planning record's task figures over time (empty if it has none)."""
    history = record.get("history") or []
    panels = []
    if "detection_probability" in record:
        particles = record["particles"]
        tracks = [(v["time"], np.asarray(v["configurations"], float)[:, :2, 2]) for v in record["vehicles"]]
        grid, probability, _ = detection_over_time(
            tracks, particles["times"], particles["positions"], record["sensor_radius"], record["detection_time_s"]
        )
        panels.append(("probability of detection", "mission time [s]", grid, probability))
    if "area_along_path" in record:
        along = record["area_along_path"]
        panels.append(("covered area [m²]", "mission time [s]", along["time_s"], along["area"]))
    for key, label in (
        ("cost", "best cost"),
        ("area", "best covered area [m²]"),
        ("probability", "best probability of detection"),
    ):
        if history and key in history[0]:
            panels.append((label, "planning time [s]", [h["time_s"] for h in history], [h[key] for h in history]))
    return panels


def plot_task(record, path=None, title=None):
    """The task figure of a planning result record over time: the best cost (or covered area, or
    probability of detection) against planning time from its "history"; for a coverage the covered
    area along the path over mission time ("area_along_path"), for a target search the probability of
    detection over mission time (`detection_over_time`). Returns the `Figure`, or None
    for a record without either."""
    from matplotlib.figure import Figure

    panels = _history_panels(record)
    if not panels:
        return None
    figure = Figure(figsize=(5.5 * len(panels), 3.6), layout="constrained")
    axes = figure.subplots(1, len(panels), squeeze=False)[0]
    for axis, (label, xlabel, x, y) in zip(axes, panels):
        axis.step(x, y, where="post", marker="o" if len(x) < 40 else None)
        axis.set_xlabel(xlabel)
        axis.set_ylabel(label)
        axis.grid(True, alpha=0.3)
    if title:
        figure.suptitle(title)
    if path is not None:
        save_png(figure, path)
    return figure


def plot_result(record, directory, stem):
    """Writes the PNGs of a result record to ``directory``: ``STEM_trajectory.png`` (`plot_trajectory`,
    when the record has a trajectory of ≥ 2 knots on SO(3), SE(2), SE(3), R² or R³) and ``STEM_task.png``
    (`plot_task`, for planning records). Returns the paths written."""
    from pathlib import Path

    directory = Path(directory)
    written = []
    name = record.get("program", stem)
    if record.get("group") in _SHAPES and len(record.get("time", [])) >= 2:
        verdict = "succeeded" if record.get("success") else "failed"
        written.append(
            save_png(plot_trajectory(record, title=f"{name} ({verdict})"), directory / f"{stem}_trajectory.png")
        )
    task = plot_task(record, title=name)
    if task is not None:
        written.append(save_png(task, directory / f"{stem}_task.png"))
    return written


def plot_table(rows, x, panels, path=None, title=None, xlabel=None, log_x=False):
    """A benchmark table as curves against the column ``x``: one panel per (ylabel, series), a series
    being (key, label) or (key, low key, high key, label) with a shaded band between low and high.
    Missing values (None) leave gaps. Returns the `Figure` (written to ``path`` if given)."""
    from matplotlib.figure import Figure

    def column(key):
        return np.array([np.nan if row.get(key) is None else float(row[key]) for row in rows])

    xs = column(x)
    figure = Figure(figsize=(5.5 * len(panels), 3.8), layout="constrained")
    axes = figure.subplots(1, len(panels), squeeze=False)[0]
    for axis, (ylabel, series) in zip(axes, panels):
        for entry in series:
            key, label = entry[0], entry[-1]
            (line,) = axis.plot(xs, column(key), marker="o", label=label)
            if len(entry) == 4:
                axis.fill_between(
                    xs, column(entry[1]), column(entry[2]), color=line.get_color(), alpha=0.2, linewidth=0
                )
        axis.set_xlabel(xlabel or x)
        axis.set_ylabel(ylabel)
        if log_x:
            axis.set_xscale("log")
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize="small")
    if title:
        figure.suptitle(title)
    if path is not None:
        save_png(figure, path)
    return figure
