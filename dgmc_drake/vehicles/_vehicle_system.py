"""The Drake `LeafSystem` shared by every vehicle: ports, the periodic update, pose and geometry.

A vehicle's discrete state starts with its configuration g (n×n, row-major) and its body velocity ξ
(k); nonholonomic vehicles append their shape r and shape velocity u. Subclasses define `group`,
`control_names`, `initial_state` and `step(state, control) -> state`; the system's periodic update
(period h, at t = 0, h, 2h, …) is exactly `step`, so a Diagram and a bare loop agree step for step.

Scalar types: float and AutoDiffXd only (`ToAutoDiffXd`, `Linearize`). There is no symbolic form: the
Lie-group steps solve an implicit equation by Newton iterations and the nonholonomic steps branch on
values, so `ToSymbolic` raises `SymbolicNotSupported`, `ToSymbolicMaybe` returns None, and `step` refuses
symbolic entries with the same error, before any arithmetic.

States a step accepts: the configuration must be a group element to `lie.MEMBERSHIP_TOLERANCE` (1e-6 in
the residual, e.g. max |RᵀR − I|), so adding 1e-6 to a rotation entry makes a state `step` refuses.
Perturb states on the group with `retract` (and measure differences with `local`, its inverse) instead.
"""

from __future__ import annotations

import sys
from functools import cache
from typing import TYPE_CHECKING

import numpy as np
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    FramePoseVector_,
    GeometryFrame,
    GeometryInstance,
    MakePhongIllustrationProperties,
    ProximityProperties,
    Rgba,
    Shape,
)
from pydrake.math import RigidTransform, RigidTransform_, RotationMatrix_
from pydrake.systems.framework import LeafSystem_

from dgmc_drake import checks
from dgmc_drake.lie import to_rigid_transform
from dgmc_drake.mechanics.lie_group import require_finite

if TYPE_CHECKING:
    from collections.abc import Sequence
    from typing import Any

    from numpy.typing import ArrayLike
    from pydrake.autodiffutils import AutoDiffXd
    from pydrake.geometry import FrameId, GeometryId, SceneGraph, SourceId
    from pydrake.systems.framework import DiagramBuilder, SystemScalarConverter


class SymbolicNotSupported(TypeError, RuntimeError):
    """A vehicle was asked for a symbolic form (symbolic entries in `step`, or `ToSymbolic`): a `TypeError`,
    and a `RuntimeError` as Drake's own refusal of an unsupported scalar conversion is."""


@cache
def VehicleSystem_(T: type) -> type:
    """The vehicle base class for the scalar type T (float or AutoDiffXd)."""

    class VehicleSystem(LeafSystem_[T]):
        """Base of the vehicles (see the subclasses for each model and its state layout).

        Ports:
            control (input, vector): the vehicle's controls, sampled at the start of each step and held
                over it. Required, as Drake's required inputs are: if it is neither connected nor fixed, the
                first update raises a `RuntimeError` naming the vehicle and the port. For zero control
                connect a `ConstantVectorSource` of zeros or ``FixValue`` the port with zeros.
            state (output, vector): the discrete state.
            pose (output, abstract `RigidTransform`): the configuration (SE(2) embedded in the plane z = 0,
                SO(3) at the origin).
            velocity (output, vector): the body velocity ξ.
            geometry_pose (output, abstract `FramePoseVector`): the body frame's pose for `SceneGraph`,
                once `register_geometry` has been called (empty before).

        Local coordinates: `retract(state, delta)` moves a state on its manifold (the configuration
        by g·τ(δ_g), the rest added) and `local(state, reference)` is its inverse; `tangent_size` is the
        length of δ. Finite differences, linearisations and LQR in these coordinates never leave the
        group (see the module docstring for the membership tolerance `step` applies).
        """

        group = None
        control_names = ()
        control_parameter_names = ()
        """The entries of the control vector that are control parameters φ (Sec. 2.7: they set the control
        directions and carry no effort cost), e.g. the helicopter's blade angles; the rest are inputs u."""

        def __init__(self, h: float, name: str, converter: SystemScalarConverter | None = None) -> None:
            if converter is None:
                LeafSystem_[T].__init__(self)
            else:
                LeafSystem_[T].__init__(self, converter=converter)
            self.h = checks.time_step(h, "h")
            self.set_name(name)
            k = self.group.dim
            initial = self.initial_state()
            self._state_size = len(initial)
            self.DeclareVectorInputPort("control", len(self.control_names))
            state_index = self.DeclareDiscreteState(initial)
            self.DeclarePeriodicDiscreteUpdateEvent(self.h, 0.0, self._update)
            self.DeclareStateOutputPort("state", state_index)
            # Outputs depend on the discrete state only (no feedthrough), so controllers can close loops.
            state_only = {self.xd_ticket()}
            self.DeclareAbstractOutputPort(
                "pose",
                lambda: AbstractValue.Make(RigidTransform_[T]()),
                self._calc_pose,
                prerequisites_of_calc=state_only,
            )
            self.DeclareVectorOutputPort("velocity", k, self._calc_velocity, prerequisites_of_calc=state_only)
            self.DeclareAbstractOutputPort(
                "geometry_pose",
                lambda: AbstractValue.Make(FramePoseVector_[T]()),
                self._calc_geometry_pose,
                prerequisites_of_calc=state_only,
            )
            self._source_id = None
            self._frame_id = None
            # TemplateSystem gives each class a ToSymbolic that fails with Drake's generic message; this
            # one says why (the conversions declared are to float and AutoDiffXd only).
            self.ToSymbolic = self._refuse_to_symbolic

        # ------------------------------------------------------------------ the model (subclasses)
        def initial_state(self, *args, **kwargs) -> np.ndarray:
            """A state vector (subclasses document their arguments)."""
            raise NotImplementedError

        def step(self, state: ArrayLike, control: ArrayLike | None = None) -> np.ndarray:
            """One step of the discrete dynamics outside a Diagram: the next state vector."""
            raise NotImplementedError

        def parameters(self) -> dict[str, Any]:
            """The model parameters as a JSON-ready dict: the keyword arguments of the constructor."""
            raise NotImplementedError

        def __reduce__(self):
            """Pickling (to reach worker processes, `dgmc_drake.batch`): the vehicle is rebuilt from its
            template (e.g. `Boat_`), its scalar type and `parameters()`, as a fresh system with the same
            model and name (no context, no registered geometry)."""
            from pydrake.common.cpp_template import TemplateBase

            cls = type(self)
            module = sys.modules.get(cls.__module__)
            for attribute, value in vars(module).items() if module is not None else ():
                params = value.get_param_set(cls) if isinstance(value, TemplateBase) else ()
                if params:
                    return (
                        _rebuild_vehicle,
                        (cls.__module__, attribute, min(params), self.parameters(), self.get_name()),
                    )
            raise TypeError(
                f"{cls.__name__}: only a vehicle made from a module-level system template can be pickled "
                "(it is rebuilt from its parameters in the receiving process)"
            )

        # ------------------------------------------------------------------ state vectors
        @property
        def state_size(self) -> int:
            """Length of the state vector."""
            return self._state_size

        def state_slices(self) -> dict[str, slice | int]:
            """{name: slice or index} of the state vector's named parts: "configuration" (g row-major) and
            "velocity" (ξ); nonholonomic vehicles add "shape", "shape_velocity" and each shape coordinate
            and its rate by name (e.g. the car's "steering" and "steering_rate")."""
            n2 = self.group.n**2
            return {"configuration": slice(0, n2), "velocity": slice(n2, n2 + self.group.dim)}

        def state_index(self, name: str) -> slice | int:
            """The slice or index of the named part of the state vector (`state_slices`), or a `ValueError`
            listing the names."""
            slices = self.state_slices()
            if name not in slices:
                raise ValueError(f"{self.get_name()} has no state entry {name!r}; its names: {', '.join(slices)}")
            return slices[name]

        def configuration(self, state: ArrayLike) -> np.ndarray:
            """g from a state vector."""
            n = self.group.n
            return _entries(state[: n * n]).reshape(n, n)

        def velocity(self, state: ArrayLike) -> np.ndarray:
            """ξ from a state vector."""
            start = self.group.n**2
            return _entries(state[start : start + self.group.dim])

        def _control(self, control):
            if control is None:
                return np.zeros(len(self.control_names))
            self._refuse_symbolic(control, "control")
            u = checks.vector(control, "control", len(self.control_names))
            if u.ndim != 1:
                raise ValueError(f"control must be a vector of shape ({len(self.control_names)},), got shape {u.shape}")
            return checks.moderate(u, "control")

        def _state_argument(self, state, name="state"):
            self._refuse_symbolic(state, name)
            return checks.moderate(checks.vector(state, name, self.state_size), name)

        symbolic_reason = "its discrete update has no symbolic form"
        """Why `step` has no symbolic form (subclasses say), for `SymbolicNotSupported`'s message."""

        def _refuse_symbolic(self, value, name):
            """`SymbolicNotSupported` if ``value`` holds `symbolic.Expression`/`Variable` entries."""
            array = np.asarray(value) if not isinstance(value, np.ndarray) else value
            if array.dtype == object and checks.is_symbolic(array):
                kind = next(type(e).__name__ for e in array.flat if isinstance(e, checks.SYMBOLIC_TYPES))
                raise SymbolicNotSupported(
                    f"{_class_name(type(self))}.step takes float or AutoDiffXd values, got symbolic "
                    f"{kind} entries in {name}; {self.symbolic_reason}"
                )

        def _refuse_to_symbolic(self):
            """`ToSymbolic`, refused: the vehicles convert to float and AutoDiffXd only (`SymbolicNotSupported`)."""
            raise SymbolicNotSupported(
                f"{_class_name(type(self))} ({self.get_name()!r}) converts to float and AutoDiffXd only "
                f"(ToAutoDiffXd, Linearize), not to symbolic.Expression: {self.symbolic_reason}; "
                "ToSymbolicMaybe() returns None"
            )

        # ------------------------------------------------------------------ local coordinates
        @property
        def tangent_size(self) -> int:
            """Length of the local coordinates δ of `retract` and `local` (subclasses)."""
            raise NotImplementedError

        def retract(self, state: ArrayLike, delta: ArrayLike, map: str | None = None) -> np.ndarray:
            """state ⊕ δ: the state moved in local coordinates δ (subclasses document the layout)."""
            raise NotImplementedError

        def local(self, state: ArrayLike, reference: ArrayLike, map: str | None = None) -> np.ndarray:
            """state ⊖ reference: the δ with ``retract(reference, δ) == state`` (subclasses)."""
            raise NotImplementedError

        def linearize(self, state: ArrayLike, control: ArrayLike | None) -> tuple[np.ndarray, np.ndarray]:
            """(A, B): the step in local coordinates about a state x̄ and control ū, δ⁺ = A δ + B δu to first
            order, δ⁺ = local(step(retract(x̄, δ), ū + δu), step(x̄, ū)); A is tangent_size × tangent_size, B
            tangent_size × len(control). Exact, through AutoDiffXd (the implicit Lie-group steps by the implicit
            function theorem). At δ = 0 the charts of cay and exp agree to first order (dτ₀ = I), so (A, B) is
            the same for either map."""
            if T is not float:
                raise TypeError(f"{self.get_name()}: linearize takes the float vehicle, not its AutoDiffXd twin")
            state, _ = self._element_of(state, "state")
            u = self._control(control)
            twin = self.ToAutoDiffXd()  # converted now: a copy kept would miss later changes (e.g. `Boat.set_wind`)
            d = self.tangent_size
            z = InitializeAutoDiff(np.concatenate([np.zeros(d), u])).ravel()
            following = twin.step(twin.retract(state, z[:d], "cay"), z[d:])
            J = ExtractGradient(twin.local(following, self.step(state, u), "cay"))
            return J[:, :d], J[:, d:]

        def _chart(self, map, default):
            """The group's τ map ``map`` ("cay" or "exp"; None: ``default``) for `retract` and `local`."""
            name = default if map is None else map
            if name not in ("cay", "exp"):
                raise ValueError(f"map must be 'cay' or 'exp' (None: {default!r}), got {map!r}")
            return self.group.tau(name)

        def _delta_argument(self, delta):
            self._refuse_symbolic(delta, "delta")
            d = checks.vector(delta, "delta", self.tangent_size)
            if d.ndim != 1:
                raise ValueError(f"delta must be a vector of shape ({self.tangent_size},), got shape {d.shape}")
            return d

        def checked_state(self, state: ArrayLike, name: str = "state") -> np.ndarray:
            """One state vector, checked: its length, finite and moderate entries, its configuration on the group
            (to `lie.MEMBERSHIP_TOLERANCE`); a `ValueError` naming ``name`` otherwise."""
            return self._element_of(state, name)[0]

        def checked_control(self, control: ArrayLike | None) -> np.ndarray:
            """One control vector, checked: its length, finite and moderate entries (None: zeros)."""
            return self._control(control)

        def _element_of(self, state, name):
            """(state vector, its configuration checked as a group element) for `retract` and `local`."""
            state = self._state_argument(state, name)
            if state.ndim != 1:
                raise ValueError(
                    f"{name} must be one state vector of shape ({self.state_size},), got shape {state.shape}"
                )
            return state, self.group.checked_element(self.configuration(state), f"{name} configuration")

        def _next_state(self, state):
            """The state a step returns, or `ConvergenceError` if it is not finite (a diverged step)."""
            return require_finite(state, "the next state", self.get_name())

        def simulate(self, state: ArrayLike, controls: ArrayLike) -> np.ndarray:
            """States x_0..x_K for the controls u_0..u_{K−1} (array (K, m)): repeated `step`."""
            states = [_entries(state)]
            for u in np.asarray(controls):
                states.append(self.step(states[-1], u))
            return np.array(states)

        # ------------------------------------------------------------------ Drake callbacks
        def _input(self, context):
            port = self.get_input_port(0)
            if not port.HasValue(context):
                m = len(self.control_names)
                raise RuntimeError(
                    f"{self.get_name()}: input port 'control' ({m} entries: {', '.join(self.control_names)}) is "
                    "not connected; connect it (for zero control, a ConstantVectorSource of np.zeros("
                    f"{m})) or FixValue it: vehicle.GetInputPort('control').FixValue(context, np.zeros({m}))"
                )
            return port.Eval(context)

        def _update(self, context, discrete_state):
            discrete_state.set_value(self.step(self._state(context), self._input(context)))

        def _state(self, context):
            return context.get_discrete_state_vector().CopyToVector()

        def pose(self, configuration: ArrayLike) -> RigidTransform | RigidTransform_[AutoDiffXd]:
            """The configuration as a Drake `RigidTransform` (`RigidTransform_[T]` for Drake scalars)."""
            g = self.group.checked_element(configuration, "configuration")
            if T is float:
                if self.group.name == "SO3":
                    return RigidTransform_[T](RotationMatrix_[T](np.asarray(g, dtype=float)), np.zeros(3))
                return to_rigid_transform(g)
            R, p = np.eye(3, dtype=object) * T(1.0), np.array([T(0.0)] * 3, dtype=object)
            if g.shape == (3, 3) and self.group.name == "SO3":
                R = g
            elif g.shape == (4, 4):
                R, p = g[:3, :3], g[:3, 3]
            else:  # planar groups: rotation about z, translation in the plane
                R[:2, :2], p[:2] = g[:2, :2], g[:2, -1]
            return RigidTransform_[T](RotationMatrix_[T](R), p)

        def _calc_pose(self, context, output):
            output.set_value(self.pose(self.configuration(self._state(context))))

        def _calc_velocity(self, context, output):
            output.SetFromVector(self.velocity(self._state(context)))

        def _calc_geometry_pose(self, context, output):
            poses = FramePoseVector_[T]()
            if self._frame_id is not None:
                poses.set_value(self._frame_id, self.pose(self.configuration(self._state(context))))
            output.set_value(poses)

        # ------------------------------------------------------------------ SceneGraph
        def default_shape(self) -> Shape:
            """The shape drawn for the body (subclasses override)."""
            raise NotImplementedError

        def register_geometry(
            self,
            scene_graph: SceneGraph,
            shape: Shape | Sequence[Any] | None = None,
            rgba: Sequence[float] = (0.8, 0.5, 0.2, 1.0),
            proximity: bool | ProximityProperties | None = True,
        ) -> SourceId:
            """Registers the body with `scene_graph`: a frame and its shapes, with the illustration role
            and (``proximity``, default True) the proximity role, so the user's own SceneGraph queries
            (distances, contacts against obstacles registered in the same SceneGraph) see the vehicle.

            ``shape``: a Drake `Shape` (default `default_shape()`), or a sequence of shapes and
            ``(pose, shape)`` pairs, the pose a `RigidTransform` or a 4×4 matrix in the body frame.
            ``proximity``: True (empty `ProximityProperties`, enough for distance queries), False (no
            proximity role), or the `ProximityProperties` to give every shape.
            Connect ``get_output_port("geometry_pose")`` to ``scene_graph.get_source_pose_port(source_id)``
            (`connect_geometry` does both in a builder). Returns the source id; `geometry_ids` lists the
            registered geometries.
            """
            if self._source_id is not None:
                raise ValueError(f"{self.get_name()}: geometry is already registered")
            pieces = _geometry_pieces(self.default_shape() if shape is None else shape)
            if proximity is True:
                properties = ProximityProperties()
            elif proximity is False or proximity is None:
                properties = None
            elif isinstance(proximity, ProximityProperties):
                properties = proximity
            else:
                raise TypeError(f"proximity must be True, False or ProximityProperties, got {type(proximity).__name__}")
            illustration = MakePhongIllustrationProperties(np.asarray(Rgba(*rgba).rgba))
            self._source_id = scene_graph.RegisterSource(self.get_name())
            self._frame_id = scene_graph.RegisterFrame(self._source_id, GeometryFrame(f"{self.get_name()}_body"))
            self._geometry_ids = []
            for i, (pose, piece) in enumerate(pieces):
                name = f"{self.get_name()}_shape" + ("" if len(pieces) == 1 else f"_{i}")
                instance = GeometryInstance(pose, piece, name)
                instance.set_illustration_properties(illustration)
                if properties is not None:
                    instance.set_proximity_properties(properties)
                self._geometry_ids.append(scene_graph.RegisterGeometry(self._source_id, self._frame_id, instance))
            return self._source_id

        @property
        def geometry_ids(self) -> list[GeometryId]:
            """The `GeometryId`s `register_geometry` registered, in the order of its shapes (empty before)."""
            return list(getattr(self, "_geometry_ids", ()))

        @property
        def frame_id(self) -> FrameId | None:
            """The body's `FrameId` in the SceneGraph (None before `register_geometry`)."""
            return self._frame_id

        def connect_geometry(
            self,
            builder: DiagramBuilder,
            scene_graph: SceneGraph,
            shape: Shape | Sequence[Any] | None = None,
            rgba: Sequence[float] = (0.8, 0.5, 0.2, 1.0),
            proximity: bool | ProximityProperties | None = True,
        ) -> SourceId:
            """`register_geometry` and the connection of geometry_pose to the scene graph, in `builder`."""
            source_id = self.register_geometry(scene_graph, shape, rgba, proximity)
            builder.Connect(self.GetOutputPort("geometry_pose"), scene_graph.get_source_pose_port(source_id))
            return source_id

    return VehicleSystem


VehicleSystem = VehicleSystem_(float)


def _entries(values):
    """A vector of floats, or of Drake scalars (AutoDiffXd) kept as objects."""
    array = np.asarray(values)
    return array if array.dtype == object else array.astype(float)


def _class_name(cls):
    """The vehicle's public name (its template's, e.g. "Helicopter" for `Helicopter_[float]`)."""
    from pydrake.common.cpp_template import TemplateBase

    module = sys.modules.get(cls.__module__)
    for attribute, value in vars(module).items() if module is not None else ():
        if isinstance(value, TemplateBase) and value.get_param_set(cls):
            return attribute.rstrip("_")
    return cls.__name__


def _geometry_pieces(shape):
    """[(RigidTransform, Shape)] from one Shape, one (pose, Shape) pair, or a sequence of Shapes and pairs;
    a pose is a `RigidTransform` or a 4×4 SE(3) matrix."""
    from dgmc_drake.lie import SE3

    def is_pose(value):
        if isinstance(value, RigidTransform):
            return True
        try:
            return np.shape(value) == (4, 4)
        except ValueError:  # ragged
            return False

    def is_pair(item):
        return isinstance(item, (list, tuple)) and len(item) == 2 and isinstance(item[1], Shape) and is_pose(item[0])

    items = (
        [shape]
        if isinstance(shape, Shape) or is_pair(shape)
        else list(shape)
        if isinstance(shape, (list, tuple))
        else []
    )
    if not items:
        raise TypeError(
            f"shape must be a Drake Shape, a (pose, Shape) pair or a non-empty sequence of them, got {shape!r}"
        )
    pieces = []
    for i, item in enumerate(items):
        if isinstance(item, Shape):
            pieces.append((RigidTransform(), item))
            continue
        if not is_pair(item):
            raise TypeError(f"shape[{i}] must be a Drake Shape or a (pose, Shape) pair, got {item!r}")
        pose, piece = item
        if not isinstance(pose, RigidTransform):
            name = f"shape[{i}] pose"
            pose = RigidTransform(
                np.asarray(SE3.checked_element(checks.moderate(checks.as_array(pose, name), name), name), float)
            )
        pieces.append((pose, piece))
    return pieces


def _rebuild_vehicle(module, template, param, parameters, name):
    """The inverse of `VehicleSystem.__reduce__`."""
    import importlib

    vehicle = getattr(importlib.import_module(module), template)[param](**parameters)
    vehicle.set_name(name)
    return vehicle
