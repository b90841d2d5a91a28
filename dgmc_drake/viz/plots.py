"""Plots of a trajectory over time: configuration, body velocities, controls and control parameters
(the panels of the thesis' Fig. 2.7, 2.8 and 2.11), as PNG.

    plot_trajectory(solution.trajectory, "boat.png", vehicle=boat)    # a DiscreteTrajectory
    plot_trajectory(read_result("canyon.json"), "canyon.png")          # or a result record

Configurations are drawn at the nodes t_k; velocities ξ_k and controls c_k belong to the segments
[t_k, t_{k+1}) and are drawn as steps held over them (the zero-order hold the vehicles apply). For
SE(2) the configuration is (θ, x, y); for SE(3) the position and the roll–pitch–yaw angles; for SO(3)
roll–pitch–yaw. Uses matplotlib's object API (no pyplot state, no display needed).
"""

import io

import numpy as np

from dgmc_drake.results import write_bytes_atomic

_VELOCITY_NAMES = {"SO3": ("ω_x", "ω_y", "ω_z"), "SE2": ("ω", "v_x", "v_y"),
                   "SE3": ("ω_x", "ω_y", "ω_z", "v_x", "v_y", "v_z")}
_SHAPES = {"SO3": (3, 3), "SE2": (3, 3), "SE3": (4, 4)}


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
        parameters = source.get("control_parameters")
        parameters = None if parameters is None else np.asarray(parameters, dtype=float)
        names = parameter_names = None
        if vehicle is not None:
            split = set(vehicle.control_parameter_names)
            names = [n for n in vehicle.control_names if n not in split]
            parameter_names = list(vehicle.control_parameter_names)
    else:
        if vehicle is None:
            raise ValueError("plot_trajectory: a DiscreteTrajectory needs its vehicle (vehicle=...) for the control names")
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
        raise ValueError(f"plot_trajectory: needs configurations at every one of ≥ 2 times, got {g.shape[0]} "
                         f"configurations for {len(time)} times")
    segments = len(time) - 1
    for label, array in (("velocities", xi), ("controls", inputs)):
        if array.ndim != 2 or array.shape[0] not in (segments, segments + 1):
            raise ValueError(f"plot_trajectory: {label} must have one row per segment ({segments}), got shape {array.shape}")
    if not np.all(np.isfinite(time)) or np.any(np.diff(time) <= 0):
        raise ValueError("plot_trajectory: time must be finite and increasing")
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
    """Per-segment values as steps over [t_k, t_{k+1})."""
    rows = values[: len(time) - 1]
    for column, name in enumerate(names):
        axis.step(time, np.append(rows[:, column], rows[-1, column]), where="post", label=name)


def plot_trajectory(trajectory_or_result, path=None, vehicle=None, title=None):
    """Plots a `DiscreteTrajectory` (with its ``vehicle``) or a result record (a dict as written by
    ``--out``; ``vehicle`` optional, for the control names) and writes a PNG to ``path`` (atomically) if
    given. Returns the matplotlib `Figure`."""
    from matplotlib.figure import Figure

    group, time, g, xi, inputs, names, parameters, parameter_names = _series(trajectory_or_result, vehicle)
    panels = ["configuration"] + (["attitude"] if group == "SE3" else []) + ["velocity", "controls"]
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
            elif group == "SE3":
                for i, label in enumerate("xyz"):
                    axis.plot(time, g[:, i, 3], label=f"{label} [m]")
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
            _held(axis, time, inputs, names)
            axis.set_ylabel("controls")
        else:
            _held(axis, time, parameters, parameter_names)
            axis.set_ylabel("control\nparameters [rad]")
        axis.grid(True, alpha=0.3)
        axis.legend(loc="upper right", fontsize="small", ncols=3)
    axes[-1].set_xlabel("t [s]")
    if title:
        figure.suptitle(title)
    if path is not None:
        buffer = io.BytesIO()
        figure.savefig(buffer, format="png", dpi=100)
        write_bytes_atomic(path, buffer.getvalue())
    return figure
