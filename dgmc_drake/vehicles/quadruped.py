"""A LittleDog-like quadruped for statically stable crossing of rough terrain (thesis Sec. 5.3.1.3).

Only static poses are modelled (no dynamics, so no LeafSystem). The thesis plans "a sequence of discrete
poses each of which is statically stable".

Kinematics:
- Body frame: x forward, y left, z up. Its pose is (x, y, z, ψ): position and heading. Roll and pitch
  are held at zero, a simplification of ours; the thesis does not say.
- The centre of mass is at the body origin. The hips sit at (±hip_x, ±hip_y, 0) in the body frame.
- Legs: `LEGS` = left front, right front, left hind, right hind, in that order everywhere. The crawl
  gait swings them in the order `CRAWL` = left hind, left front, right hind, right front (LittleDog's).
- Each leg is a hip abduction joint about the body x axis, then hip flexion and a knee, with a thigh
  l₁ and a shank l₂ in the leg's plane. A foot f is reachable from its hip h when
  r_min ≤ |f − h| ≤ r_max, with r_min = |l₁ − l₂| + margin and r_max = l₁ + l₂ − margin, and the foot
  lies at least r_min below the hip. `leg_angles` solves the inverse kinematics (for drawing and
  checks).

Defaults (roughly LittleDog's): hip_x = 0.10 m, hip_y = 0.045 m, l₁ = 0.075 m, l₂ = 0.085 m, reach
margin 0.01 m.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from dgmc_drake import checks

if TYPE_CHECKING:
    from typing import Any

    from numpy.typing import ArrayLike

LEGS = ("left_front", "right_front", "left_hind", "right_hind")
CRAWL = (2, 0, 3, 1)
"""Swing order of the crawl gait, as indices into `LEGS`: left hind, left front, right hind, right front."""
CYCLIC = (0, 2, 3, 1)
"""The legs counter-clockwise seen from above (left front, left hind, right hind, right front): support
triangles taken in this order are counter-clockwise while the feet keep their places round the body."""


class Quadruped:
    """Static-pose model of a LittleDog-like quadruped (module docstring).

    Args: hip_x, hip_y (m), thigh l₁, shank l₂ (m), reach_margin (m).
    """

    def __init__(
        self,
        hip_x: float = 0.10,
        hip_y: float = 0.045,
        thigh: float = 0.075,
        shank: float = 0.085,
        reach_margin: float = 0.01,
    ) -> None:
        self.hip_x = checks.positive(hip_x, "hip_x")
        self.hip_y = checks.positive(hip_y, "hip_y")
        self.thigh = checks.positive(thigh, "thigh")
        self.shank = checks.positive(shank, "shank")
        self.reach_margin = float(reach_margin)
        if not 0 <= self.reach_margin < min(self.thigh, self.shank):
            raise ValueError(f"reach_margin must lie in [0, {min(self.thigh, self.shank):g}), got {reach_margin!r}")
        self.r_min = abs(self.thigh - self.shank) + self.reach_margin
        self.r_max = self.thigh + self.shank - self.reach_margin
        self.hip_offsets = np.array(
            [[hip_x, hip_y, 0.0], [hip_x, -hip_y, 0.0], [-hip_x, hip_y, 0.0], [-hip_x, -hip_y, 0.0]]
        )

    def parameters(self) -> dict[str, float]:
        return {
            "hip_x": self.hip_x,
            "hip_y": self.hip_y,
            "thigh": self.thigh,
            "shank": self.shank,
            "reach_margin": self.reach_margin,
        }

    def hips(self, body: ArrayLike) -> np.ndarray:
        """(4, 3) hip positions in the world for a body pose (x, y, z, ψ); any scalar type."""
        x, y, z, psi = body
        c, s = np.cos(psi), np.sin(psi)
        o = self.hip_offsets
        return np.array([[x + c * o[i, 0] - s * o[i, 1], y + s * o[i, 0] + c * o[i, 1], z + o[i, 2]] for i in range(4)])

    def nominal_feet(self, body: ArrayLike, height: float | None = None) -> np.ndarray:
        """(4, 3) feet below the hips, spread outwards by a quarter of hip_y (z at the body's height minus
        ``height``, default 0.8 r_max)."""
        x, y, z, psi = body
        spread = np.array(
            [
                [0.0, 0.25 * self.hip_y, 0],
                [0.0, -0.25 * self.hip_y, 0],
                [0.0, 0.25 * self.hip_y, 0],
                [0.0, -0.25 * self.hip_y, 0],
            ]
        )
        c, s = np.cos(psi), np.sin(psi)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        feet = self.hips(body) + spread @ R.T
        feet[:, 2] = z - (0.8 * self.r_max if height is None else height)
        return feet

    def leg_angles(
        self, body: ArrayLike, foot: ArrayLike, leg: int, tolerance: float = 1e-6
    ) -> tuple[float, float, float]:
        """(abduction, hip flexion, knee) of one leg reaching a world-frame foot position (knee bent
        backwards). Raises ValueError when the foot is out of reach by more than ``tolerance`` (m)."""
        hip = self.hips(body)[leg]
        x, y, z, psi = body
        c, s = np.cos(psi), np.sin(psi)
        d = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) @ (np.asarray(foot, float) - hip)  # body frame
        r = float(np.linalg.norm(d))
        if not (self.r_min - tolerance <= r <= self.r_max + tolerance) or d[2] > -self.r_min + tolerance:
            raise ValueError(
                f"{LEGS[leg]} foot at distance {r:.4g} m from its hip "
                f"(reach [{self.r_min:.4g}, {self.r_max:.4g}] m, below the hip)"
            )
        abduction = np.arctan2(d[1], -d[2])
        down = np.hypot(d[1], d[2])  # in the leg plane: forward d[0], downward `down`
        cos_knee = (r**2 - self.thigh**2 - self.shank**2) / (2 * self.thigh * self.shank)
        knee = np.arccos(np.clip(cos_knee, -1.0, 1.0))
        flexion = np.arctan2(d[0], down) + np.arctan2(self.shank * np.sin(knee), self.thigh + self.shank * np.cos(knee))
        return float(abduction), float(flexion), float(knee)

    def forward(self, body: ArrayLike, leg: int, angles: ArrayLike) -> np.ndarray:
        """World foot position of one leg at (abduction, flexion, knee): the inverse of `leg_angles`."""
        abduction, flexion, knee = angles
        forward = self.thigh * np.sin(flexion) + self.shank * np.sin(flexion - knee)
        down = self.thigh * np.cos(flexion) + self.shank * np.cos(flexion - knee)
        d = np.array([forward, down * np.sin(abduction), -down * np.cos(abduction)])
        x, y, z, psi = body
        c, s = np.cos(psi), np.sin(psi)
        return self.hips(body)[leg] + np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ d


def support_margin(com_xy: ArrayLike, feet_xy: np.ndarray) -> list[Any]:
    """The smallest signed distance from a point to the edges of a triangle of feet (positive inside,
    vertices counter-clockwise): the static stability margin. Any scalar type."""
    margins = []
    for i in range(3):
        a, b = feet_xy[i], feet_xy[(i + 1) % 3]
        edge = b - a
        length = np.sqrt(edge[0] ** 2 + edge[1] ** 2)
        margins.append((edge[0] * (com_xy[1] - a[1]) - edge[1] * (com_xy[0] - a[0])) / length)
    return margins
