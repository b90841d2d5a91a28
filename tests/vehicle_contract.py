"""The probes of a Lie-group vehicle's declared force structure: what its flags promise (``force_is_control``,
``control_affine``, ``force_depends_on_velocity``, ``force_depends_on_configuration``) and its control
covectors, checked at random points against its own `body_force` and against finite differences."""

import numpy as np


def check_force_structure(vehicle, samples=3, seed=13):
    """Raises AssertionError naming the first declared property that `vehicle.body_force` contradicts."""
    rng = np.random.default_rng(seed)
    name, dim = vehicle.get_name(), vehicle.group.dim
    names = list(vehicle.control_names)
    parameters = [names.index(p) for p in vehicle.control_parameter_names]
    inputs = [i for i in range(len(names)) if i not in parameters]
    for _ in range(samples):
        g, xi, c = vehicle.group.exp(rng.normal(size=dim)), rng.normal(size=dim), rng.normal(size=len(names))
        F, dF_dg, dF_dxi = vehicle.body_force(g, xi, c)
        if not vehicle.force_depends_on_velocity:
            assert not np.any(dF_dxi), f"{name}: force_depends_on_velocity is False but dF/dξ ≠ 0"
        if not vehicle.force_depends_on_configuration:
            assert not np.any(dF_dg), f"{name}: force_depends_on_configuration is False but dF/dg ≠ 0"
        if vehicle.force_is_control:
            assert np.allclose(F, c, rtol=0, atol=1e-12) and not np.any(dF_dg) and not np.any(dF_dxi), (
                f"{name}: force_is_control is True but F ≠ u"
            )
        if not vehicle.control_affine:
            continue
        phi = c[parameters]
        B = np.asarray(vehicle.control_covectors(*phi), float)
        external = c.copy()
        external[inputs] = 0.0
        unforced = vehicle.body_force(g, xi, external)[0]
        assert np.allclose(F - unforced, B @ c[inputs], atol=1e-12), f"{name}: F − f_ext ≠ B(φ) u"
        assert np.allclose(unforced, vehicle.body_force(g, xi, np.zeros(len(names)))[0], atol=1e-12), (
            f"{name}: f_ext depends on the control parameters"
        )
        if not parameters:
            continue
        D = np.asarray(vehicle.control_covector_derivatives(*phi), float)
        step = 1e-6
        for j in range(len(parameters)):
            e = np.zeros(len(parameters))
            e[j] = step
            fd = (
                np.asarray(vehicle.control_covectors(*(phi + e)), float)
                - np.asarray(vehicle.control_covectors(*(phi - e)), float)
            ) / (2 * step)
            assert np.allclose(D[:, :, j], fd, atol=1e-6), (
                f"{name}: control_covector_derivatives disagrees with differences of its covectors"
            )
