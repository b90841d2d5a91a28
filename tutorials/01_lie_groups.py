# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 1. Lie groups and the Cayley map
#
# A vehicle's configuration is an element g of a Lie group G: a rotation R ∈ SO(3) for a spinning
# body, a planar pose in SE(2) for a boat or a car, a pose (R, x) ∈ SE(3) for a helicopter. Its velocity
# is a body-fixed vector ξ in the Lie algebra 𝔤 (for SE(3), ξ = (ω, v): angular velocity first).
#
# The discrete mechanics of the thesis moves from one configuration to the next by a map τ: 𝔤 → G,
#
#     g_{k+1} = g_k τ(h ξ_k)                                                     (2.9)
#
# and offers two choices of τ (Sec. 2.3):
#
# - the **exponential map**, exp(ξ) = γ(1) for the one-parameter subgroup with γ'(0) = ξ: constant
#   body velocity for one unit of time, a screw motion on SE(3);
# - the **Cayley map**, cay(ξ) = (I − ξ/2)⁻¹ (I + ξ/2): rational, so it and its derivatives (2.14) have
#   no transcendental functions and no singular branches, and it goes into a `MathematicalProgram` as
#   symbolic expressions. On SO(3) it is (2.32): cay(ω̂) = I + 4/(4 + |ω|²) (ω̂ + ω̂²/2).
#
# The Cayley map "provides only an approximation to the geodesic flow" (end of Sec. 2.3). This tutorial
# measures how good an approximation: where the two agree, where they part, and that cay still lands
# exactly on the group.
#
# Run it: `dgmc tutorial lie-groups`, or `python tutorials/01_lie_groups.py`, or open it in Jupyter
# through jupytext. `DGMC_TUTORIAL_SHORT=1` makes it a short run that exits by itself.

# %%
import numpy as np
from pydrake.geometry import Rgba
from scipy.linalg import expm

from dgmc_drake.lie import SE3, SO3
from dgmc_drake.viz.interactive import Controls, short_run
from dgmc_drake.viz.meshcat_draw import draw_trajectory, start_meshcat

SHORT = short_run()

# %% [markdown]
# ## Both maps land on the group
#
# Take a body velocity ξ = (ω, v) ∈ 𝔰𝔢(3) and map it both ways. Our exp is a closed form (a polynomial
# in ad with coefficient functions of θ² = |ω|²); check it against scipy's matrix exponential of the
# hat matrix, an independent computation. cay is exact rational arithmetic. Both results must be
# rigid motions: RᵀR = I, det R = 1, last row (0, 0, 0, 1).

# %%
xi = np.array([0.3, -0.2, 0.9, 1.0, 0.5, 0.0])
g_exp, g_cay = SE3.exp(xi), SE3.cay(xi)
print(f"exp(ξ) against scipy expm(ξ̂): {np.abs(g_exp - expm(SE3.hat(xi))).max():.1e}")
print(f"exp(ξ) in SE(3): {SE3.is_element(g_exp, 1e-12)}; cay(ξ) in SE(3): {SE3.is_element(g_cay, 1e-12)}")
print(
    f"log(exp(ξ)) − ξ: {np.abs(SE3.log(g_exp) - xi).max():.1e}; "
    f"cay⁻¹(cay(ξ)) − ξ: {np.abs(SE3.cay_inv(g_cay) - xi).max():.1e}"
)
assert np.abs(g_exp - expm(SE3.hat(xi))).max() < 1e-12
assert SE3.is_element(g_exp, 1e-12) and SE3.is_element(g_cay, 1e-12)
assert np.abs(SE3.cay_inv(g_cay) - xi).max() < 1e-12 and np.abs(SE3.log(g_exp) - xi).max() < 1e-12

# %% [markdown]
# ## They agree to second order
#
# Expand both in ξ: exp(ξ) = I + ξ + ξ²/2 + ξ³/6 + …, cay(ξ) = I + ξ + ξ²/2 + ξ³/4 + …. The difference
# starts at the third power, so halving ξ should divide |exp(ξ) − cay(ξ)| by 2³ = 8. In the integrator
# (2.9) the argument is hξ: one step of the Cayley integrator differs from the exponential one by
# O(h³), the size of a second-order method's local error. That is why both give second-order
# integrators.

# %%
scales = [1.0, 0.5, 0.25, 0.125, 0.0625]
gaps = [np.abs(SE3.exp(s * xi) - SE3.cay(s * xi)).max() for s in scales]
ratios = [a / b for a, b in zip(gaps, gaps[1:])]
for s, gap in zip(scales, gaps):
    print(f"  |ξ| × {s:<6g} |exp − cay| = {gap:.3e}")
print("halving ξ divides |exp − cay| by " + ", ".join(f"{r:.2f}" for r in ratios) + " (third order: 8)")
assert abs(ratios[-1] - 8) < 0.2

# %% [markdown]
# ## They part at large angles
#
# On SO(3) both maps rotate about the axis of ω. exp turns by θ = |ω|; cay by 2 atan(θ/2), which is θ
# for small θ but never reaches π. So cay cannot reach a half turn at all, and cay⁻¹ blows up near one
# (like 1/(π − θ)): in a DMOC problem no single step may be a half turn, and the initial guesses of Sec.
# 2.9.1 interpolate with exp when the ends are far apart.

# %%
for theta in (0.1, 1.0, 2.0, np.pi, 10.0):
    omega = theta * np.array([0.0, 0.6, 0.8])
    turned = np.linalg.norm(SO3.log(SO3.cay(omega)))
    print(
        f"  θ = {theta:6.3f}: exp turns {np.linalg.norm(SO3.log(SO3.exp(omega))):6.3f} rad (θ modulo a full turn), "
        f"cay turns {turned:6.3f} rad = 2 atan(θ/2)"
    )
    assert abs(turned - 2 * np.arctan(theta / 2)) < 1e-9

# %% [markdown]
# ## Slide ξ, watch exp against cay
#
# The Meshcat page (its address is printed below) draws the two curves t ↦ exp(tξ) (blue) and
# t ↦ cay(tξ) (orange) for t ∈ [0, 1], with body frames (red x, green y, blue z) along each. With ω = 0
# both are the same straight line. Turn ω up and exp becomes a helix (a screw about a fixed axis) while
# cay turns less and bends its translation differently. The printed gap is |exp(ξ) − cay(ξ)|. Click
# "Stop" (or press Ctrl-C) to end.

# %%
meshcat = start_meshcat()
controls = Controls(meshcat)
names = ["ω_x", "ω_y", "ω_z", "v_x", "v_y", "v_z"]
for name, value in zip(names, xi):
    controls.slider(name, -4.0, 4.0, 0.05, value)
samples = np.linspace(0.0, 1.0, 9 if SHORT else 41)
checked = []


def update(values, events):
    x = np.array([values[name] for name in names])
    curves = {}
    for label, tau, colour in (("exp", SE3.exp, Rgba(0.1, 0.3, 0.9, 1)), ("cay", SE3.cay, Rgba(0.95, 0.5, 0.0, 1))):
        g = tau(samples[:, None] * x)
        curves[label] = g
        draw_trajectory(meshcat, f"/tutorial/{label}", g, frame_length=0.15, rgba=colour, camera=not checked)
    angle = np.linalg.norm(x[:3])
    gap = np.abs(curves["exp"][-1] - curves["cay"][-1]).max()
    on_group = bool(SE3.is_element(curves["cay"], 1e-9).all())
    print(
        f"  ξ = {np.round(x, 2).tolist()}: |ω| = {angle:.2f} rad, cay turns {2 * np.arctan(angle / 2):.2f}; "
        f"|exp(ξ) − cay(ξ)| = {gap:.3e}; cay(tξ) in SE(3) for all t: {on_group}"
    )
    assert on_group
    checked.append(gap)


controls.loop(update, script=[{"ω_z": 2.5}, {"v_x": 0.0, "v_y": 0.0, "v_z": 0.0, "ω_x": 0.0, "ω_y": 0.0, "ω_z": 0.0}])
if SHORT:  # the script's last step is ξ = 0, where both maps give the identity
    assert checked[-1] == 0.0
print(
    f"lie groups: exp and cay agree to third order (ratio {ratios[-1]:.2f}), both land on SE(3); "
    f"problems drawn: {len(checked)}"
)
