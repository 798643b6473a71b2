"""The 2-link planar arm of eq 53 (Section 5): point masses m_i at link ends, rotor inertias J_i."""

from __future__ import annotations

import math

from .jit import kernel

TWO_LINK = 0

# params layout: [m1, m2, r1, r2, J1, J2, g]; Section 5: m = 0.5, 1.5 kg, r = 1.0, 0.8 m,
# J = 5.0 kg m^2 (printed "kg m"), g = 9.8 m/s^2.


@kernel(inline=True)
def two_link_entries(params, q1, q2, dq1, dq2, coriolis_form):
    """M, C, G of eq 53 at one state as scalars, (M11, M12, M22, C11, C12, C21, C22, G1, G2)
    (M21 = M12). coriolis_form 0: Christoffel C (skew Mdot - 2C); 1: C as printed.

    cos(q1 + q2) is cos q1 cos q2 - sin q1 sin q2, from the sine and cosine of each angle: two
    sincos calls instead of a sincos and two cos (libm's calls are about half of a closed-loop
    period's time), within an ulp or two of cos(q1 + q2) and, for large angles, closer to it than
    libm's cos of the rounded sum."""
    m1, m2, r1, r2, j1, j2, g = params[0], params[1], params[2], params[3], params[4], params[5], params[6]
    sin1, cos1 = math.sin(q1), math.cos(q1)
    sin2, cos2 = math.sin(q2), math.cos(q2)
    cos12 = cos1 * cos2 - sin1 * sin2
    coupling = m2 * r1 * r2 * sin2
    inertia11 = (m1 + m2) * r1**2 + m2 * r2**2 + j1 + 2.0 * m2 * r1 * r2 * cos2
    inertia12 = m2 * r2**2 + m2 * r1 * r2 * cos2
    inertia22 = m2 * r2**2 + j2
    if coriolis_form == 0:
        coriolis = (-coupling * dq2, -coupling * (dq1 + dq2), coupling * dq1, 0.0)
    else:
        coriolis = (-coupling * dq1, -2.0 * coupling * dq1, 0.0, coupling * dq2)
    gravity2 = m2 * r2 * g * cos12
    return (inertia11, inertia12, inertia22, coriolis[0], coriolis[1], coriolis[2], coriolis[3],
            (m1 + m2) * r1 * g * cos1 + gravity2, gravity2)


@kernel(inline=True)
def two_link_terms(params, q, dq, coriolis_form, inertia, coriolis, gravity):
    """Write M, C, G of eq 53 (:func:`two_link_entries`) into the given arrays."""
    (inertia[0, 0], inertia[0, 1], inertia[1, 1], coriolis[0, 0], coriolis[0, 1], coriolis[1, 0], coriolis[1, 1],
     gravity[0], gravity[1]) = two_link_entries(params, q[0], q[1], dq[0], dq[1], coriolis_form)
    inertia[1, 0] = inertia[0, 1]
