"""The Drake `LeafSystem` shared by every vehicle: ports, the periodic update, pose and geometry.

A vehicle's discrete state starts with its configuration g (n×n, row-major) and its body velocity ξ
(k); nonholonomic vehicles append their shape r and shape velocity u. Subclasses define `group`,
`control_names`, `initial_state` and `step(state, control) -> state`; the system's periodic update
(period h, at t = 0, h, 2h, …) is exactly `step`, so a Diagram and a bare loop agree step for step.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import FramePoseVector, GeometryFrame, GeometryInstance, MakePhongIllustrationProperties, Rgba
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem

from dgmc_drake.lie import _checks, to_rigid_transform
from dgmc_drake.mechanics import check_positive


class VehicleSystem(LeafSystem):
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

    def __init__(self, h, name):
        LeafSystem.__init__(self)
        self.h = check_positive(h, "h")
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
        self.DeclareAbstractOutputPort("pose", lambda: AbstractValue.Make(RigidTransform()), self._calc_pose,
                                       prerequisites_of_calc=state_only)
        self.DeclareVectorOutputPort("velocity", k, self._calc_velocity, prerequisites_of_calc=state_only)
        self.DeclareAbstractOutputPort("geometry_pose", lambda: AbstractValue.Make(FramePoseVector()),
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
        """The model parameters as a JSON-ready dict."""
        raise NotImplementedError

    def default_shape(self):
        """The shape drawn for the body."""
        raise NotImplementedError

    # ------------------------------------------------------------------ state vectors
    @property
    def state_size(self):
        """Length of the state vector."""
        return self._state_size

    def configuration(self, state):
        """g from a state vector."""
        n = self.group.n
        return np.asarray(state[: n * n], dtype=float).reshape(n, n)

    def velocity(self, state):
        """ξ from a state vector."""
        start = self.group.n ** 2
        return np.asarray(state[start: start + self.group.dim], dtype=float)

    def _control(self, control):
        if control is None:
            return np.zeros(len(self.control_names))
        u = _checks.vector(control, "control", len(self.control_names))
        if u.ndim != 1 or u.dtype == object:
            raise ValueError(f"control must be a float vector of shape ({len(self.control_names)},), got shape {u.shape}")
        return u

    def _state_argument(self, state):
        return _checks.vector(state, "state", self.state_size)

    def simulate(self, state, controls):
        """States x_0..x_K for the controls u_0..u_{K−1} (array (K, m)): repeated `step`."""
        states = [np.asarray(state, dtype=float)]
        for u in np.asarray(controls, dtype=float):
            states.append(self.step(states[-1], u))
        return np.array(states)

    # ------------------------------------------------------------------ Drake callbacks
    def _input(self, context):
        port = self.get_input_port(0)
        return port.Eval(context) if port.HasValue(context) else np.zeros(len(self.control_names))

    def _update(self, context, discrete_state):
        state = context.get_discrete_state_vector().CopyToVector()
        discrete_state.set_value(self.step(state, self._input(context)))

    def _state(self, context):
        return context.get_discrete_state_vector().CopyToVector()

    def pose(self, configuration):
        """The configuration as a Drake `RigidTransform`."""
        if self.group.n == 3 and self.group.name == "SO3":
            return RigidTransform(RotationMatrix(self.group.checked_element(configuration, "configuration")), np.zeros(3))
        return to_rigid_transform(configuration)

    def _calc_pose(self, context, output):
        output.set_value(self.pose(self.configuration(self._state(context))))

    def _calc_velocity(self, context, output):
        output.SetFromVector(self.velocity(self._state(context)))

    def _calc_geometry_pose(self, context, output):
        poses = FramePoseVector()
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
        instance = GeometryInstance(RigidTransform(), shape or self.default_shape(), f"{self.get_name()}_shape")
        instance.set_illustration_properties(MakePhongIllustrationProperties(np.asarray(Rgba(*rgba).rgba)))
        scene_graph.RegisterGeometry(self._source_id, self._frame_id, instance)
        return self._source_id

    def connect_geometry(self, builder, scene_graph, shape=None):
        """`register_geometry` and the connection of geometry_pose to the scene graph, in `builder`."""
        source_id = self.register_geometry(scene_graph, shape)
        builder.Connect(self.GetOutputPort("geometry_pose"), scene_graph.get_source_pose_port(source_id))
        return source_id
