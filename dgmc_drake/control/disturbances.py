"""Seeded disturbances for the vehicles' ``disturbance`` input: a world-frame force that varies in time.

`OrnsteinUhlenbeckForce(size, sigma, correlation_time, h, seed)`: the Ornstein–Uhlenbeck process
df = −f/τ dt + σ√(2/τ) dW sampled exactly at the steps t_k = k h,

    f_{k+1} = a f_k + σ √(1 − a²) w_k,   a = exp(−h/τ),   w_k ~ N(0, I),

started in its stationary law (f_0 ~ N(0, σ²I)), so every f_k has standard deviation σ per axis and
neighbours correlate by a. The draws w_k come from ``numpy.random.default_rng((seed, k))``: the sequence is
a function of the seed and the step alone, whatever order a Simulator asks for it in. Its ``force`` output
holds f_k over [t_k, t_{k+1}), the step the vehicle's periodic update at t_k takes.
"""

import numpy as np
from pydrake.systems.framework import LeafSystem

from dgmc_drake import checks


def step_index(t, h):
    """The step k ≥ 0 whose interval [k h, (k + 1) h) holds time t (to 1e-6 of a step, so t = k h itself is step
    k): the step a vehicle's periodic update at t takes."""
    return max(0, int(np.floor(t / h + 1e-6)))


class OrnsteinUhlenbeckForce(LeafSystem):
    """A seeded Ornstein–Uhlenbeck force held per step (module docstring).

    Args:
        size: its length (3 for the helicopter's m/s², 2 for the boat's N).
        sigma: the stationary standard deviation per axis (≥ 0), or one per axis.
        correlation_time: τ, s (> 0).
        h: the step it is held over (the vehicle's h).
        seed: the seed (an integer ≥ 0).
        mean: a constant added to the process (default 0), e.g. a steady current.
    """

    def __init__(self, size, sigma, correlation_time, h, seed=0, mean=0.0):
        LeafSystem.__init__(self)
        self.size = checks.positive_integer(size, "size")
        self.sigma = checks.nonnegative(sigma, "sigma", (self.size,))
        self.mean = np.broadcast_to(np.asarray(mean, dtype=float), (self.size,)).copy()
        if not np.all(np.isfinite(self.mean)):
            raise ValueError(f"mean must be finite, got {mean!r}")
        self.correlation_time, self.h = checks.positive(correlation_time, "correlation_time"), checks.time_step(h)
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        self.seed = int(seed)
        self.a = float(np.exp(-self.h / self.correlation_time))
        self._values = [self.sigma * self._draw(0)]
        self.DeclareVectorOutputPort("force", self.size, self._calc_force, prerequisites_of_calc={self.time_ticket()})

    def _draw(self, k):
        return np.random.default_rng((self.seed, k)).standard_normal(self.size)

    def value(self, k):
        """f_k + mean: the force over step k (k ≥ 0)."""
        k = max(int(k), 0)
        scale = self.sigma * np.sqrt(1 - self.a**2)
        while len(self._values) <= k:
            self._values.append(self.a * self._values[-1] + scale * self._draw(len(self._values)))
        return self._values[k] + self.mean

    def sample(self, steps):
        """(steps, size): the forces over steps 0..steps − 1, for loops outside a Diagram."""
        return np.array([self.value(k) for k in range(int(steps))]).reshape(-1, self.size)

    def _calc_force(self, context, output):
        output.SetFromVector(self.value(step_index(context.get_time(), self.h)))
