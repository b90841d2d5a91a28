"""The Drake `LeafSystem` shared by every vehicle: ports, the periodic update, pose and geometry.

A vehicle's discrete state starts with its configuration g (n×n, row-major) and its body velocity ξ
(k); nonholonomic vehicles append their shape r and shape velocity u. Subclasses define `group`,
`control_names`, `initial_state` and `step(state, control) -> state`; the system's periodic update
(period h, at t = 0, h, 2h, …) is exactly `step`, so a Diagram and a bare loop agree step for step.
"""

import sys
from functools import cache

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import FramePoseVector_, GeometryFrame, GeometryInstance, MakePhongIllustrationProperties, Rgba
from pydrake.math import RigidTransform_, RotationMatrix_
from pydrake.systems.framework import LeafSystem_

from dgmc_drake.lie import _checks, to_rigid_transform
from dgmc_drake.mechanics.lie_group import require_finite


@cache
def VehicleSystem_(T):
    """The vehicle base class for the scalar type T (float or AutoDiffXd)."""

    class VehicleSystem(LeafSystem_[T]):
        """Base of the vehicles (see the subclasses for each model and its state layout).

        Ports:
            control (input, vector): the vehicle's controls, sampled at the start of each step and held
                over it; unconnected means zero.
            state (output, vector): the discrete state.
            pose (output, abstract `RigidTransform`): the configuration (SE(2) embedded in the plane z = 0,
                SO(3) at the origin).
            velocity (output, vector): the body velocity ξ.
            geometry_pose (output, abstract `FramePoseVector`): the body frame's pose for `SceneGraph`,
                once `register_geometry` has been called (empty before).
        """

        group = None
        control_names = ()
        control_parameter_names = ()
        """The entries of the control vector that are control parameters φ (Sec. 2.7: they set the control
        directions and carry no effort cost), e.g. the helicopter's blade angles; the rest are inputs u."""

        def __init__(self, h, name, converter=None):
            if converter is None:
                LeafSystem_[T].__init__(self)
            else:
                LeafSystem_[T].__init__(self, converter=converter)
            self.h = _checks.time_step(h, "h")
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
            self.DeclareAbstractOutputPort("pose", lambda: AbstractValue.Make(RigidTransform_[T]()), self._calc_pose,
                                           prerequisites_of_calc=state_only)
            self.DeclareVectorOutputPort("velocity", k, self._calc_velocity, prerequisites_of_calc=state_only)
            self.DeclareAbstractOutputPort("geometry_pose", lambda: AbstractValue.Make(FramePoseVector_[T]()),
                                           self._calc_geometry_pose, prerequisites_of_calc=state_only)
            self._source_id = None
            self._frame_id = None

        # ------------------------------------------------------------------ the model (subclasses)
        def initial_state(self, *args, **kwargs):
            """A state vector (subclasses document their arguments)."""
            raise NotImplementedError

        def step(self, state, control=None):
            """One step of the discrete dynamics outside a Diagram: the next state vector."""
            raise NotImplementedError

        def parameters(self):
            """The model parameters as a JSON-ready dict: the keyword arguments of the constructor."""
            raise NotImplementedError

        def __reduce__(self):
            """Pickling (to reach worker processes, `dgmc_drake.batch`): the vehicle is rebuilt from its
            template (e.g. `Boat_`), its scalar type and `parameters()`, as a fresh system with the same
            model and name (no context, no registered geometry)."""
            from pydrake.common.cpp_template import TemplateBase

            cls = type(self)
            module = sys.modules.get(cls.__module__)
            for attribute, value in (vars(module).items() if module is not None else ()):
                params = value.get_param_set(cls) if isinstance(value, TemplateBase) else ()
                if params:
                    return (_rebuild_vehicle, (cls.__module__, attribute, min(params), self.parameters(), self.get_name()))
            raise TypeError(f"{cls.__name__}: only a vehicle made from a module-level system template can be pickled "
                            "(it is rebuilt from its parameters in the receiving process)")

        # ------------------------------------------------------------------ state vectors
        @property
        def state_size(self):
            """Length of the state vector."""
            return self._state_size

        def configuration(self, state):
            """g from a state vector."""
            n = self.group.n
            return _entries(state[: n * n]).reshape(n, n)

        def velocity(self, state):
            """ξ from a state vector."""
            start = self.group.n ** 2
            return _entries(state[start: start + self.group.dim])

        def _control(self, control):
            if control is None:
                return np.zeros(len(self.control_names))
            u = _checks.vector(control, "control", len(self.control_names))
            if u.ndim != 1:
                raise ValueError(f"control must be a vector of shape ({len(self.control_names)},), got shape {u.shape}")
            return _checks.moderate(u, "control")

        def _state_argument(self, state):
            return _checks.moderate(_checks.vector(state, "state", self.state_size), "state")

        def _next_state(self, state):
            """The state a step returns, or `ConvergenceError` if it is not finite (a diverged step)."""
            return require_finite(state, "the next state", self.get_name())

        def simulate(self, state, controls):
            """States x_0..x_K for the controls u_0..u_{K−1} (array (K, m)): repeated `step`."""
            states = [_entries(state)]
            for u in np.asarray(controls):
                states.append(self.step(states[-1], u))
            return np.array(states)

        # ------------------------------------------------------------------ Drake callbacks
        def _input(self, context):
            port = self.get_input_port(0)
            return port.Eval(context) if port.HasValue(context) else np.zeros(len(self.control_names))

        def _update(self, context, discrete_state):
            discrete_state.set_value(self.step(self._state(context), self._input(context)))

        def _state(self, context):
            return context.get_discrete_state_vector().CopyToVector()

        def pose(self, configuration):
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
        def default_shape(self):
            """The shape drawn for the body (subclasses override)."""
            raise NotImplementedError

        def register_geometry(self, scene_graph, shape=None, rgba=(0.8, 0.5, 0.2, 1.0)):
            """Registers the body with `scene_graph` (a frame and one illustration shape).

            Connect ``get_output_port("geometry_pose")`` to ``scene_graph.get_source_pose_port(source_id)``
            (`connect_geometry` does both in a builder). Returns the source id.
            """
            if self._source_id is not None:
                raise ValueError(f"{self.get_name()}: geometry is already registered")
            self._source_id = scene_graph.RegisterSource(self.get_name())
            self._frame_id = scene_graph.RegisterFrame(self._source_id, GeometryFrame(f"{self.get_name()}_body"))
            instance = GeometryInstance(RigidTransform_[float](), shape or self.default_shape(), f"{self.get_name()}_shape")
            instance.set_illustration_properties(MakePhongIllustrationProperties(np.asarray(Rgba(*rgba).rgba)))
            scene_graph.RegisterGeometry(self._source_id, self._frame_id, instance)
            return self._source_id

        def connect_geometry(self, builder, scene_graph, shape=None):
            """`register_geometry` and the connection of geometry_pose to the scene graph, in `builder`."""
            source_id = self.register_geometry(scene_graph, shape)
            builder.Connect(self.GetOutputPort("geometry_pose"), scene_graph.get_source_pose_port(source_id))
            return source_id

    return VehicleSystem


VehicleSystem = VehicleSystem_(float)


def _entries(values):
    """A vector of floats, or of Drake scalars (AutoDiffXd) kept as objects."""
    array = np.asarray(values)
    return array if array.dtype == object else array.astype(float)


def _rebuild_vehicle(module, template, param, parameters, name):
    """The inverse of `VehicleSystem.__reduce__`."""
    import importlib

    vehicle = getattr(importlib.import_module(module), template)[param](**parameters)
    vehicle.set_name(name)
    return vehicle
