"""What the planners need from a vehicle: its symmetry, its trims and how to compute its maneuvers.

Primitives are invariant under a symmetry group G' that acts on the left of the configuration (thesis
Sec. 4.3.1, 4.4.3): a primitive computed from a reference state can be placed anywhere by a ∈ G', and
its states become (a·g_k, the velocities and shape unchanged) — body velocities are left-invariant. An
element of G' is kept as a matrix of the vehicle's own group, so placing and composing are matrix
products:

- `HelicopterModel`: G' = SO(2) × R³ (yaw about the world vertical, translations), 4×4 matrices.
- `CarModel`: G' = SE(2), 3×3. The car's wheel angle ψ is cyclic (no force depends on it) and is not
  tracked across primitives: each primitive's ψ starts from its reference value.
- `PointMassModel`: G' = R² (translations), 3×3.

Each model gives the trims (steady motions, each a reference state with constant controls that the
vehicle's own integrator keeps steady: `vehicle.step` is the only dynamics used), the maneuvers to
compute between them (pairs of trim names), and `solve_maneuver`, one seeded DMOC solve of a maneuver:
the vehicle from the reference state of one trim to the other trim's velocity and attitude, anywhere in
the G'-orbit (free displacement), with minimum control effort. The library (`primitives.py`) keeps the
best of several seeds.

The cost of a primitive is the control effort Σ_k h |u_k|² over the inputs (the helicopter's blade
angles are control parameters and carry no cost, Sec. 2.7): the discrete ∫|u|² dt, "fuel" in Sec. 4.4.3.
"""

from dataclasses import dataclass

import numpy as np

from dgmc_drake import checks
from dgmc_drake.vehicles.helicopter import CONTROL_BOUNDS as HELICOPTER_CONTROL_BOUNDS


@dataclass(frozen=True)
class Trim:
    """A steady motion: the vehicle state at the identity of G' and the constant controls that keep it
    steady under the vehicle's integrator."""

    name: str
    state: np.ndarray
    controls: np.ndarray


@dataclass(frozen=True)
class Maneuver:
    """A maneuver to compute: from trim ``start`` to trim ``end`` in ``duration`` seconds."""

    start: str
    end: str
    duration: float


class PlanningModel:
    """Base of the planning models (see the module docstring). Subclasses set ``vehicle``, ``dimension``
    (the workspace, 2 or 3) and implement `trims`, `maneuvers`, `solve_maneuver`, `project`."""

    dimension = 2
    name = "model"
    cyclic_indices = ()
    """State entries no force depends on and no primitive matches (the car's wheel angle)."""
    reverses = False
    """Whether the vehicle drives backwards as readily as forwards (the car)."""

    def __init__(self, vehicle, time_weight=0.0):
        self.vehicle = vehicle
        self.h = vehicle.h
        self.time_weight = checks.nonnegative(time_weight, "time_weight")
        names = list(vehicle.control_names)
        self.input_indices = np.array(
            [i for i, n in enumerate(names) if n not in vehicle.control_parameter_names], dtype=int
        )
        n = vehicle.group.n
        self._n = n

    # ---------------------------------------------------------------- state layout
    def configuration(self, state):
        """The configuration g (n×n) of a state vector (or of each row of an array of them)."""
        state = np.asarray(state, dtype=float)
        return state[..., : self._n * self._n].reshape(state.shape[:-1] + (self._n, self._n))

    def place(self, a, states):
        """States moved by a ∈ G' (a matrix of the vehicle's group): g ↦ a·g, the rest unchanged."""
        states = np.array(states, dtype=float)
        g = self.configuration(states)
        states[..., : self._n * self._n] = (a @ g).reshape(states.shape[:-1] + (self._n * self._n,))
        return states

    def position(self, a):
        """The workspace position (dimension,) of an element of G' or of a configuration."""
        return np.asarray(a)[..., : self.dimension, -1]

    def heading(self, a):
        """The heading (rad) of an element of G' (0 for translations only)."""
        a = np.asarray(a)
        return np.arctan2(a[..., 1, 0], a[..., 0, 0])

    def element(self, position, heading=0.0):
        """The element of G' at a workspace position and heading."""
        raise NotImplementedError

    def project(self, g):
        """The element of G' nearest a configuration g whose attitude is a trim's (for displacements)."""
        raise NotImplementedError

    def turning(self):
        """{trim: (kind, value)}: how the planner's greedy sequencing prices facing away from where it goes.
        ("arc", r): the vehicle turns on arcs of radius r (m), so the distance to a point is the shortest
        path of curvature ≤ 1/r (Dubins) to it; ("spin", w): it turns on the spot, at w metres of flight
        per radian of turn. Default: ("spin", 0) for every trim, the straight-line distance."""
        return {t.name: ("spin", 0.0) for t in self.trims()}

    def bounds(self):
        """(velocity_bounds, control_bounds) for a DMOC problem of this vehicle (`path_optimization.refine_plan`):
        the limits its primitives respect."""
        return None, None

    def effort(self, controls):
        """The primitive cost Σ_k h (|u_k|² + w_t) over the inputs, w_t = ``time_weight``."""
        controls = np.atleast_2d(np.asarray(controls, dtype=float))
        return float(self.h * (np.sum(controls[:, self.input_indices] ** 2) + self.time_weight * len(controls)))

    def simulate(self, state, controls):
        """The vehicle's own integrator from a state: states x_0..x_K."""
        return self.vehicle.simulate(state, controls)

    def parameters(self):
        """Everything that defines the library: the vehicle's parameters and the model's settings."""
        return {
            "vehicle": self.vehicle.get_name(),
            "vehicle_parameters": self.vehicle.parameters(),
            "model": self.name,
            "time_weight": self.time_weight,
            "settings": self.settings(),
        }

    def settings(self):
        return {}

    def trims(self):
        raise NotImplementedError

    def maneuvers(self):
        raise NotImplementedError

    def solve_maneuver(self, start, end, duration, seed, solver="snopt"):
        """One seeded solve: (controls (K, m), success, status) — the library re-simulates them."""
        raise NotImplementedError


def _guess_noise(seed, shape, scale):
    return np.random.default_rng(seed).normal(scale=scale, size=shape) if seed else np.zeros(shape)


class PointMassModel(PlanningModel):
    """A planar point mass (`PointMass`, dimension 2): rest and constant velocities in ``directions``
    evenly spread headings at each of ``speeds``; maneuvers start and stop (rest ↔ each velocity) and
    turn by one direction step at the same speed, and change speed along a direction."""

    dimension = 2
    name = "point_mass"

    def __init__(self, vehicle=None, speeds=(1.0,), directions=8, max_force=4.0, time_weight=1.0):
        from dgmc_drake.vehicles import PointMass

        vehicle = PointMass(dimension=2, h=0.1) if vehicle is None else vehicle
        if vehicle.group.dim != 2:
            raise ValueError(
                f"PointMassModel plans in the plane: give a PointMass(dimension=2), got dimension {vehicle.group.dim}"
            )
        super().__init__(vehicle, time_weight)
        self.speeds = tuple(checks.positive(s, "speeds") for s in speeds)
        if max(self.speeds) > vehicle.max_speed:
            raise ValueError(f"speeds {self.speeds} exceed the vehicle's max_speed {vehicle.max_speed}")
        self.directions = checks.positive_integer(directions, "directions")
        self.max_force = checks.positive(max_force, "max_force")

    def settings(self):
        return {"speeds": list(self.speeds), "directions": self.directions, "max_force": self.max_force}

    def element(self, position, heading=0.0):
        a = np.eye(3)
        a[:2, 2] = position
        return a

    def project(self, g):
        return self.element(self.position(g))

    def bounds(self):
        # |v_i| ≤ max_speed/√2 keeps the speed under the vehicle's governor, which DMOC does not model
        speed = 0.99 * self.vehicle.max_speed / np.sqrt(2)
        return (-speed, speed), (-self.max_force, self.max_force)

    def _velocity(self, speed, i):
        angle = 2 * np.pi * i / self.directions
        return speed * np.array([np.cos(angle), np.sin(angle)])

    def trims(self):
        rest = Trim("rest", np.concatenate([np.eye(3).ravel(), np.zeros(2)]), np.zeros(2))
        out = [rest]
        for s, speed in enumerate(self.speeds):
            for i in range(self.directions):
                out.append(
                    Trim(f"v{s}_{i}", np.concatenate([np.eye(3).ravel(), self._velocity(speed, i)]), np.zeros(2))
                )
        return out

    def maneuvers(self):
        out = []
        for s, speed in enumerate(self.speeds):
            ramp = max(2 * speed / self.max_force, 2 * self.h)
            for i in range(self.directions):
                name = f"v{s}_{i}"
                out += [Maneuver("rest", name, ramp), Maneuver(name, "rest", ramp)]
                turn = 2 * speed * np.sin(np.pi / self.directions) * 2 / self.max_force
                out += [
                    Maneuver(name, f"v{s}_{(i + 1) % self.directions}", max(turn, 2 * self.h)),
                    Maneuver(name, f"v{s}_{(i - 1) % self.directions}", max(turn, 2 * self.h)),
                ]
                if s + 1 < len(self.speeds):
                    faster = f"v{s + 1}_{i}"
                    change = max(2 * (self.speeds[s + 1] - speed) / self.max_force, 2 * self.h)
                    out += [Maneuver(name, faster, change), Maneuver(faster, name, change)]
        return out

    def solve_maneuver(self, start, end, duration, seed, solver="snopt"):
        from dgmc_drake.optimization import DmocProblem

        N = max(2, int(round(duration / self.h)))
        g0 = self.configuration(start.state)
        problem = DmocProblem(
            self.vehicle,
            N,
            (g0, self.vehicle.velocity(start.state)),
            (None, self.vehicle.velocity(end.state)),
            h=self.h,
            control_bounds=(-self.max_force, self.max_force),
        )
        guess = problem.initial_guess()
        guess.controls[:] += _guess_noise(seed, guess.controls.shape, 0.2 * self.max_force)
        solution = problem.solve(solver, initial_guess=guess)
        return solution.trajectory.controls, solution.success, solution.status


class CarModel(PlanningModel):
    """The car (`Car`): rest, and forward and reverse at ``speed`` (m/s) straight and turning with
    σ = tan(steering) = ±``steering``; maneuvers start and stop (rest ↔ straight, each way) and steer in
    and out of the turns (straight ↔ turn) at constant direction of travel."""

    dimension = 2
    name = "car"
    cyclic_indices = (12,)
    reverses = True

    def __init__(self, vehicle=None, speed=1.0, steering=1.0, max_torque=2.0, max_steering_rate=4.0, time_weight=1.0):
        from dgmc_drake.vehicles import Car

        vehicle = Car(h=0.05) if vehicle is None else vehicle
        super().__init__(vehicle, time_weight)
        self.speed = checks.positive(speed, "speed")
        self.steering = checks.positive(steering, "steering")
        self.max_torque = checks.positive(max_torque, "max_torque")
        self.max_steering_rate = checks.positive(max_steering_rate, "max_steering_rate")

    def settings(self):
        return {
            "speed": self.speed,
            "steering": self.steering,
            "max_torque": self.max_torque,
            "max_steering_rate": self.max_steering_rate,
        }

    def element(self, position, heading=0.0):
        c, s = np.cos(heading), np.sin(heading)
        return np.array([[c, -s, position[0]], [s, c, position[1]], [0.0, 0.0, 1.0]])

    def bounds(self):
        return None, (
            np.array([-self.max_torque, -self.max_steering_rate]),
            np.array([self.max_torque, self.max_steering_rate]),
        )

    def turning(self):
        """Arcs of the tightest turn, radius l/σ_max, in every trim (forwards or backwards)."""
        return {t.name: ("arc", self.vehicle.axle_distance / self.steering) for t in self.trims()}

    def project(self, g):
        return self.element(self.position(g), self.heading(g))

    def _state(self, sigma, speed):
        return self.vehicle.initial_state(shape=(0.0, sigma), shape_velocity=(speed / self.vehicle.wheel_radius, 0.0))

    def trims(self):
        out = [Trim("rest", self._state(0.0, 0.0), np.zeros(2))]
        for direction, sign in (("forward", 1.0), ("reverse", -1.0)):
            for turn, sigma in (("straight", 0.0), ("left", self.steering), ("right", -self.steering)):
                out.append(Trim(f"{direction}_{turn}", self._state(sigma, sign * self.speed), np.zeros(2)))
        return out

    def maneuvers(self):
        vehicle = self.vehicle
        inertia = vehicle.wheel_inertia + vehicle.wheel_radius**2 * vehicle.mass
        ramp = max(2.0 * inertia * self.speed / vehicle.wheel_radius / self.max_torque, 0.4)
        steer = max(2.0 * self.steering / self.max_steering_rate, 0.3)
        out = []
        for direction in ("forward", "reverse"):
            straight = f"{direction}_straight"
            out += [Maneuver("rest", straight, ramp), Maneuver(straight, "rest", ramp)]
            for turn in ("left", "right"):
                out += [
                    Maneuver(straight, f"{direction}_{turn}", steer),
                    Maneuver(f"{direction}_{turn}", straight, steer),
                ]
        return out

    def solve_maneuver(self, start, end, duration, seed, solver="snopt"):
        from dgmc_drake.optimization import DiscreteUpdateProblem

        N = max(2, int(round(duration / self.h)))
        vehicle = self.vehicle
        steering, wheel_rate = vehicle.state_index("steering"), vehicle.state_index("wheel_rate")
        goal = {"steering": end.state[steering], "wheel_rate": end.state[wheel_rate], "steering_rate": 0.0}
        problem = DiscreteUpdateProblem(
            self.vehicle,
            N,
            start.state,
            goal_entries=goal,
            control_bounds=((-self.max_torque, -self.max_steering_rate), (self.max_torque, self.max_steering_rate)),
        )
        # guess: the steering ramp and the torque ramp the ends ask for, spread evenly, plus seeded noise
        guess = np.zeros((N, 2))
        guess[:, 1] = (end.state[steering] - start.state[steering]) / (N * self.h)
        inertia = self.vehicle.wheel_inertia + self.vehicle.wheel_radius**2 * self.vehicle.mass
        guess[:, 0] = inertia * (end.state[wheel_rate] - start.state[wheel_rate]) / (N * self.h)
        guess += _guess_noise(seed, guess.shape, 0.1) * np.array([self.max_torque, self.max_steering_rate])
        solution = problem.solve(
            solver,
            initial_guess=np.clip(
                guess,
                -np.array([self.max_torque, self.max_steering_rate]),
                np.array([self.max_torque, self.max_steering_rate]),
            ),
        )
        return solution.trajectory.controls, solution.success, solution.status


class HelicopterModel(PlanningModel):
    """The helicopter (`Helicopter`, h = 0.1 s by default) with discrete-exact trims
    (`Helicopter.trim(..., model="discrete")`): hover; forward flight at each of ``speeds``; turns at the
    first speed with yaw rate ±``yaw_rate``; climb and descent at the first speed with vertical speed
    ±``climb``; turning on the spot at ±``yaw_rate``; vertical ascent and descent at ±``vertical``.
    Maneuvers: hover ↔ the first speed, between consecutive speeds, the first speed ↔ each turn and each
    climb/descent, hover ↔ turning on the spot and vertical motion. Each ends at the target trim's velocity and attitude
    (roll and pitch),
    anywhere in yaw and position."""

    dimension = 3
    name = "helicopter"

    def __init__(
        self,
        vehicle=None,
        speeds=(3.0, 6.0),
        yaw_rate=0.5,
        climb=1.5,
        vertical=2.0,
        max_rate=1.0,
        rate_weight=10.0,
        time_weight=0.0,
    ):
        from dgmc_drake.vehicles import Helicopter

        vehicle = Helicopter(h=0.1) if vehicle is None else vehicle
        super().__init__(vehicle, time_weight)
        self.speeds = tuple(checks.positive(s, "speeds") for s in speeds)
        self.yaw_rate = checks.positive(yaw_rate, "yaw_rate")
        self.climb = checks.positive(climb, "climb")
        self.vertical = checks.positive(vertical, "vertical")
        self.max_rate = checks.positive(max_rate, "max_rate")
        self.rate_weight = checks.nonnegative(rate_weight, "rate_weight")
        self._trims = None

    def settings(self):
        return {
            "speeds": list(self.speeds),
            "yaw_rate": self.yaw_rate,
            "climb": self.climb,
            "vertical": self.vertical,
            "max_rate": self.max_rate,
            "rate_weight": self.rate_weight,
        }

    def element(self, position, heading=0.0):
        c, s = np.cos(heading), np.sin(heading)
        a = np.eye(4)
        a[:2, :2] = [[c, -s], [s, c]]
        a[:3, 3] = position
        return a

    def project(self, g):
        return self.element(self.position(g), self.heading(g))

    def heading(self, a):
        # the yaw of R = R_z(ψ) R_y(θ) R_x(φ): atan2(R₁₀, R₀₀)
        a = np.asarray(a)
        return np.arctan2(a[..., 1, 0], a[..., 0, 0])

    def bounds(self):
        rate = np.array([self.max_rate] * 3 + [np.inf] * 3)
        return (-rate, rate), HELICOPTER_CONTROL_BOUNDS

    def trim_requests(self):
        v0 = self.speeds[0]
        out = {"hover": ((0.0, 0.0, 0.0), 0.0)}
        for i, v in enumerate(self.speeds):
            out[f"forward_{i}"] = ((v, 0.0, 0.0), 0.0)
        out["left"] = ((v0, 0.0, 0.0), self.yaw_rate)
        out["right"] = ((v0, 0.0, 0.0), -self.yaw_rate)
        out["climb"] = ((v0, 0.0, self.climb), 0.0)
        out["descend"] = ((v0, 0.0, -self.climb), 0.0)
        out["hover_left"] = ((0.0, 0.0, 0.0), self.yaw_rate)
        out["hover_right"] = ((0.0, 0.0, 0.0), -self.yaw_rate)
        out["ascend"] = ((0.0, 0.0, self.vertical), 0.0)
        out["sink"] = ((0.0, 0.0, -self.vertical), 0.0)
        return out

    def turning(self):
        """Arcs of radius v/ω in forward flight (twice that at the higher speeds, which must slow down to
        turn); hovering turns on the spot, at the time a turn in flight at the first speed takes
        (v₀/ω metres per radian)."""
        out, v0 = {}, self.speeds[0]
        for name, (v, _) in self.trim_requests().items():
            speed = float(np.hypot(v[0], v[1]))
            out[name] = (
                ("spin", v0 / self.yaw_rate)
                if speed == 0
                else ("arc", speed / self.yaw_rate * (1.0 if speed <= v0 else 2.0))
            )
        return out

    @property
    def _straight(self):
        return {name for name, (_, omega) in self.trim_requests().items() if omega == 0.0}

    def trims(self):
        if self._trims is None:
            self._trims = []
            for name, (v, omega) in self.trim_requests().items():
                t = self.vehicle.trim(v, omega, model="discrete")
                self._trims.append(Trim(name, t.state(), t.controls))
        return self._trims

    def maneuvers(self):
        v0 = self.speeds[0]
        out = [Maneuver("hover", "forward_0", max(2.0, v0 / 1.5)), Maneuver("forward_0", "hover", max(2.0, v0 / 1.5))]
        for i in range(len(self.speeds) - 1):
            T = max(2.0, (self.speeds[i + 1] - self.speeds[i]) / 1.5)
            out += [Maneuver(f"forward_{i}", f"forward_{i + 1}", T), Maneuver(f"forward_{i + 1}", f"forward_{i}", T)]
        for name in ("left", "right", "climb", "descend"):
            out += [Maneuver("forward_0", name, 1.5), Maneuver(name, "forward_0", 1.5)]
        for name in ("hover_left", "hover_right", "ascend", "sink"):
            out += [Maneuver("hover", name, 1.5), Maneuver(name, "hover", 1.5)]
        return out

    def solve_maneuver(self, start, end, duration, seed, solver="snopt"):
        from dgmc_drake.optimization import DmocProblem

        N = max(2, int(round(duration / self.h)))
        g0, g1 = self.configuration(start.state), self.configuration(end.state)
        rate = np.array([self.max_rate] * 3 + [np.inf] * 3)
        problem = DmocProblem(
            self.vehicle,
            N,
            (g0, self.vehicle.velocity(start.state)),
            (None, self.vehicle.velocity(end.state)),
            h=self.h,
            velocity_bounds=(-rate, rate),
            control_bounds=HELICOPTER_CONTROL_BOUNDS,
        )
        # the end attitude: the body's image of the world vertical, R_N[2, 0:2] (its third entry follows)
        last = problem.g[-1]
        problem.prog.AddLinearEqualityConstraint(np.eye(2), g1[2, :2], np.array([last[2, 0], last[2, 1]]))
        if start.name in self._straight and end.name in self._straight:
            # between trims that do not turn, keep the heading: R_N[1, 0] = sin ψ cos θ = 0. Left free, the
            # effort optimum yaws while stopping, which makes the primitive hard to sequence; held, it costs
            # little more effort (measured: docs/planning.md, "Primitives and the library").
            problem.prog.AddLinearEqualityConstraint(np.ones((1, 1)), np.zeros(1), np.array([last[1, 0]]))
        # The effort is ~g² per second whatever the attitude does, so on its own it leaves the body rates
        # nearly free and the optima swing the yaw back and forth (docs/planning.md). A small rate penalty
        # Σ h w|ω|² picks the smooth one; the primitive's cost stays the effort.
        for k in range(N):
            problem.prog.AddQuadraticCost(
                2 * self.h * self.rate_weight * np.eye(3), np.zeros(3), problem.xi[k, :3], is_convex=True
            )
        guess = problem.initial_guess()
        guess.controls[:, :2] += _guess_noise(seed, (N, 2), 0.5)
        solution = problem.solve(
            solver,
            initial_guess=guess,
            solver_options={"Major feasibility tolerance": 1e-10} if solver == "snopt" else None,
        )
        return solution.trajectory.controls, solution.success, solution.status
