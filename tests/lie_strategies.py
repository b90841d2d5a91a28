"""Hypothesis strategies for algebra elements of the groups under test, and the groups themselves.

Algebra elements come in four regimes, as in jaxlie's and manif's tests: near the identity
(|ξ| ~ 1e-7), small (~1e-3), unit scale, and large rotation angles (min(2, max_angle/2) ≤ θ ≤ `max_angle`, just short
of the cut locus at π when max_angle < π).
"""

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from dgmc_drake.lie import SE2, SE3, SO3, MatrixGroup

SPECIALISED = (SO3, SE2, SE3)
GENERIC = {group.name: MatrixGroup(group.basis, name=f"generic {group.name}") for group in SPECIALISED}
ANGULAR = {"SO3": slice(0, 3), "SE2": slice(0, 1), "SE3": slice(0, 3)}


@st.composite
def algebra(draw, group, max_angle=3.0, max_translation=3.0):
    regime = draw(st.sampled_from(["identity", "small", "unit", "large"]))
    raw = draw(arrays(np.float64, (group.dim,), elements=st.floats(-1, 1, allow_subnormal=False)))
    x = raw * {"identity": 1e-7, "small": 1e-3, "unit": 1.0, "large": max_translation}[regime]
    angular = ANGULAR[group.name.removeprefix("generic ")]
    if regime == "large":
        direction = raw[angular]
        norm = np.linalg.norm(direction)
        if norm < 1e-3:
            direction, norm = np.eye(len(direction))[0], 1.0
        x[angular] = direction / norm * draw(st.floats(min(2.0, max_angle / 2), max_angle))
    elif regime == "unit":
        x[angular] *= min(1.0, max_angle)
    return x


def elements(group, max_angle=3.0):
    return algebra(group, max_angle).map(group.exp)
