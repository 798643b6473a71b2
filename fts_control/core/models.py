"""Manipulator models behind one interface (eq 16-18): M(q), C(q, dq), G(q) and forward dynamics.

A model is a kernel ``terms(params, q, dq, coriolis_form, M, C, G)`` filling M, C, G, in its own file (the
2-link arm of eq 53 is :mod:`fts_control.core.two_link`); :func:`manipulator_terms` dispatches on
the model's id. The true plant is the printed model; the controller's nominal model follows eq 17,
M0 = M - dM with dM = u_M M (and likewise C, G), unless ``nominal_inertia_identity`` > 0.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from .jit import kernel
from .linalg import solve_spd_into, spd_2x2_solve
from .two_link import TWO_LINK, two_link_entries, two_link_terms

# coriolis_form: which C(q, dq) a model returns.
CORIOLIS_CHRISTOFFEL = 0  # textbook Christoffel symbols: satisfies Property 2.3.2
CORIOLIS_PRINTED = 1  # eq 53 as printed: violates Property 2.3.2

ArmModel = namedtuple(
    "ArmModel", "model_id params coriolis_form uncertainty nominal_inertia_identity viscous coulomb nominal_params"
)
ArmModel.__doc__ = """A manipulator model and its uncertainty.

model_id: which model kernel; params: float64 array of its physical parameters;
coriolis_form: CORIOLIS_*; uncertainty: [u_M, u_C, u_G], the fractions dM/M, dC/C, dG/G (eq 17);
nominal_inertia_identity: if > 0, M0 = this * I (the paper's printed "M0 = 0.65I") instead of
(1 - u_M) M; viscous, coulomb: per joint, the true arm's friction tau_f = viscous dq +
coulomb sign(dq) [N m s/rad, N m] (not in the paper), unknown to the nominal model;
nominal_params: the physical parameters the nominal model of eq 17 is computed from (params, or
the nominal.* parameters: a nominal arm that differs from the true one link by link).
"""

MODEL_NAMES = {"two_link": TWO_LINK}
EXTERNAL_MODEL = -1  # model_id of an arm whose terms are computed outside the kernels (a URDF arm)


@kernel(inline=True)
def arm_terms_into(model_id, params, coriolis_form, q, dq, inertia, coriolis, gravity):
    """Write M(q), C(q, dq), G(q) (eq 16) of model ``model_id`` with physical ``params`` into the
    given arrays."""
    # One branch per model file; numba resolves it at run time at no measurable cost.
    if model_id == TWO_LINK:
        two_link_terms(params, q, dq, coriolis_form, inertia, coriolis, gravity)
    else:
        raise ValueError("unknown model id")


@kernel(inline=True)
def manipulator_terms_into(model, q, dq, inertia, coriolis, gravity):
    """Write the true M(q), C(q, dq), G(q) of the plant (eq 16) into the given arrays."""
    arm_terms_into(model.model_id, model.params, model.coriolis_form, q, dq, inertia, coriolis, gravity)


@kernel(inline=True)
def nominal_arm_terms_into(model, q, dq, inertia, coriolis, gravity):
    """Write M(q), C(q, dq), G(q) of the nominal arm parameters (eq 17 before its (1 - u)) into
    the given arrays: the true arm's unless nominal.* give others."""
    arm_terms_into(model.model_id, model.nominal_params, model.coriolis_form, q, dq, inertia, coriolis, gravity)


@kernel
def manipulator_terms(model, q, dq):
    """True M(q), C(q, dq), G(q) of the plant (eq 16)."""
    n = q.shape[0]
    inertia, coriolis, gravity = np.empty((n, n)), np.empty((n, n)), np.empty(n)
    manipulator_terms_into(model, q, dq, inertia, coriolis, gravity)
    return inertia, coriolis, gravity


@kernel
def nominal_terms(model, q, dq):
    """Nominal M0, C0, G0 of eq 17, known to the controller and the observer."""
    n = q.shape[0]
    inertia, coriolis, gravity = np.empty((n, n)), np.empty((n, n)), np.empty(n)
    nominal_arm_terms_into(model, q, dq, inertia, coriolis, gravity)
    nominal_inertia, nominal_coriolis, nominal_gravity = np.empty((n, n)), np.empty((n, n)), np.empty(n)
    nominal_terms_into(model, inertia, coriolis, gravity, nominal_inertia, nominal_coriolis, nominal_gravity)
    return nominal_inertia, nominal_coriolis, nominal_gravity


@kernel(inline=True)
def nominal_terms_into(model, inertia, coriolis, gravity, nominal_inertia, nominal_coriolis, nominal_gravity):
    """M0, C0, G0 of eq 17 from M, C, G of the nominal arm parameters at the same state
    (:func:`nominal_arm_terms_into`), written into the last three: M0 = (1 - u_M) M (or
    nominal_inertia_identity * I), C0 = (1 - u_C) C, G0 = (1 - u_G) G."""
    n = gravity.shape[0]
    identity = model.nominal_inertia_identity
    for i in range(n):
        for j in range(n):
            if identity > 0.0:
                nominal_inertia[i, j] = identity * (1.0 if i == j else 0.0)
            else:
                nominal_inertia[i, j] = (1.0 - model.uncertainty[0]) * inertia[i, j]
            nominal_coriolis[i, j] = (1.0 - model.uncertainty[1]) * coriolis[i, j]
        nominal_gravity[i] = (1.0 - model.uncertainty[2]) * gravity[i]


@kernel
def forward_dynamics(model, q, dq, torque):
    """ddq = M^-1 (tau + tau_d - C dq - G - tau_f) (eq 16, with the true arm's friction tau_f);
    ``torque`` includes the disturbance."""
    n = q.shape[0]
    acceleration = np.empty(n)
    forward_dynamics_into(model, q, dq, torque, dynamics_workspace(n), acceleration)
    return acceleration


@kernel
def dynamics_workspace(n):
    """Scratch arrays of :func:`forward_dynamics_into`, allocated once per integration step."""
    return (np.empty((n, n)), np.empty((n, n)), np.empty(n), np.empty(n), np.empty((n, n)), np.empty(n))


@kernel(inline=True)
def forward_dynamics_into(model, q, dq, torque, workspace, acceleration):
    """Allocation-free :func:`forward_dynamics`: writes ddq into ``acceleration``."""
    n = q.shape[0]
    if n == 2:
        acceleration[0], acceleration[1] = two_joint_forward_dynamics(model, q[0], q[1], dq[0], dq[1], torque[0],
                                                                      torque[1])
        return
    inertia, coriolis, gravity, residual, lower, forward = workspace
    manipulator_terms_into(model, q, dq, inertia, coriolis, gravity)
    for i in range(n):
        total = torque[i] - gravity[i]
        for j in range(n):
            total -= coriolis[i, j] * dq[j]
        if model.viscous[i] != 0.0 or model.coulomb[i] != 0.0:  # a frictionless joint subtracts nothing
            total -= model.viscous[i] * dq[i] + model.coulomb[i] * np.sign(dq[i])
        residual[i] = total
    solve_spd_into(inertia, residual, lower, forward, acceleration)


@kernel(inline=True)
def two_joint_forward_dynamics(model, q0, q1, dq0, dq1, torque0, torque1):
    """:func:`forward_dynamics_into` of a two-joint model (the eq 53 arm) on scalars: the same
    operations in the same order, the same bits, in registers instead of the M, C, G and residual
    arrays, whose stores and loads sat on the RK4 stages' critical path."""
    if model.model_id != TWO_LINK:
        raise ValueError("unknown model id")
    m00, m01, m11, c00, c01, c10, c11, g0, g1 = two_link_entries(model.params, q0, q1, dq0, dq1, model.coriolis_form)
    total0 = torque0 - g0
    total0 -= c00 * dq0
    total0 -= c01 * dq1
    if model.viscous[0] != 0.0 or model.coulomb[0] != 0.0:
        total0 -= model.viscous[0] * dq0 + model.coulomb[0] * np.sign(dq0)
    total1 = torque1 - g1
    total1 -= c10 * dq0
    total1 -= c11 * dq1
    if model.viscous[1] != 0.0 or model.coulomb[1] != 0.0:
        total1 -= model.viscous[1] * dq1 + model.coulomb[1] * np.sign(dq1)
    return spd_2x2_solve(m00, m01, m11, total0, total1)


@kernel
def nominal_free_acceleration(model, q, dq, torque):
    """M0^-1 (tau - C0 dq - G0): the nominal arm's acceleration under ``torque`` (eq 17, 20)."""
    nominal_inertia, nominal_coriolis, nominal_gravity = nominal_terms(model, q, dq)
    n = dq.shape[0]
    acceleration = np.empty(n)
    nominal_free_acceleration_into(nominal_inertia, nominal_coriolis, nominal_gravity, dq, torque,
                                   (np.empty(n), np.empty((n, n)), np.empty(n)), acceleration)
    return acceleration


@kernel(inline=True)
def nominal_free_acceleration_into(nominal_inertia, nominal_coriolis, nominal_gravity, dq, torque, workspace,
                                   acceleration):
    """:func:`nominal_free_acceleration` from M0, C0, G0 given, written into ``acceleration``;
    ``workspace``: (residual, lower, forward) of :func:`~fts_control.core.linalg.solve_spd_into`."""
    residual, lower, forward = workspace
    n = dq.shape[0]
    for i in range(n):
        total = 0.0
        for j in range(n):
            total += nominal_coriolis[i, j] * dq[j]
        residual[i] = torque[i] - total - nominal_gravity[i]
    solve_spd_into(nominal_inertia, residual, lower, forward, acceleration)


@kernel
def lumped_disturbance(model, q, dq, ddq, applied_torque):
    """d of eq 18, from the true acceleration: d = ddq - M0^-1 (tau - C0 dq - G0)."""
    return ddq - nominal_free_acceleration(model, q, dq, applied_torque)
