"""The control laws: NFSMC (eq 33), controller 1 = NFSMC + FTSC (eq 41), comparisons 2-4 (eq 54-56).

All four controllers are one kernel with different gains (the presets are applied
by :func:`fts_control.core.parameters.build`):

- controller 1 (eq 41): surface eq 31, reaching law eq 33, compensator eq 34-35 on;
- controller 2 (eq 54): controller 1 without the compensator;
- controller 3 (eq 55): the finite-time surface (C2 = 0), no K1 term, compensator on;
- controller 4 (eq 56): the NFTSM surface, reaching law eq 33, no compensator.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from .compensator import auxiliary_step_into, compensation_torque_value, saturation_excess
from .functions import saturate_into, sig, surface_alphas
from .implicit import EXPLICIT_EULER, implicit_power_step
from .jit import kernel
from .models import nominal_terms
from .observers import implausible_estimate_joint, switching
from .surfaces import sliding_surface_value, tracking_error

ReachingGains = namedtuple("ReachingGains", "k1 k2 k3 omega1 omega2 boundary_layer scheme")
ReachingGains.__doc__ = """Reaching law of eq 33: K1, K2, K3 = diag(k1), diag(k2), diag(k3)
(per joint, >= 0), omega1 > 1, 0 < omega2 < 1. boundary_layer: 0 for sign(s) as printed, > 0
for sat(s / width) (chattering reduction, not in the paper). scheme: where the law is evaluated
over a period (:func:`sampled_reaching_law`)."""

ControllerGains = namedtuple("ControllerGains", "surface reaching compensator torque_limit estimate_limit")
ControllerGains.__doc__ = """surface: SurfaceGains; reaching: ReachingGains; compensator:
CompensatorGains; torque_limit: per-joint tau_max [N m] of the actuator (eq 11); estimate_limit:
a d_hat whose torque equivalent exceeds this times tau_max is not used
(:func:`~fts_control.core.observers.implausible_estimate_joint`)."""


@kernel(inline=True)
def reaching_law(surface, joint, gains):
    """K1 Sig^w1(s) + K2 Sig^w2(s) + K3 sign(s) (eq 33), entry ``joint``, from its s."""
    return (
        gains.k1[joint] * sig(surface, gains.omega1)
        + gains.k2[joint] * sig(surface, gains.omega2)
        + gains.k3[joint] * switching(surface, gains.boundary_layer)
    )


@kernel(inline=True)
def sampled_reaching_law(surface, joint, gains, dt):
    """The reaching law of eq 33 held over a period ``dt``: at the period's start (explicit,
    :func:`reaching_law` of s_k) or at its end (implicit: R(s_{k+1}) with s_{k+1} the root of
    s_{k+1} = s_k - dt R(s_{k+1}), i.e. (s_k - s_{k+1}) / dt).

    The implicit law is the discrete sliding mode of Acary and Brogliato (2010): it brings s to 0
    in one period once |s_k| <= dt k3 (then it is s_k / dt, a finite linear gain) instead of
    switching K3 sign(s) every period, and never overshoots s = 0.
    """
    if gains.scheme == EXPLICIT_EULER:
        return reaching_law(surface, joint, gains)
    following = implicit_power_step(surface, dt, 1.0, gains.k1[joint], gains.omega1, gains.k2[joint], gains.omega2,
                                    gains.k3[joint], gains.boundary_layer)
    return (surface - following) / dt


@kernel(inline=True)
def nfsmc_torque_value(nominal_inertia, nominal_coriolis, nominal_gravity, dq, inner, joint):
    """Entry ``joint`` of tau = M0 inner + C0 dq + G0 (eq 33; eq 54 for controller 2), with
    inner = ddq_d - drift - d_hat - reaching (:func:`nfsmc_inner`)."""
    inertial = 0.0
    for j in range(dq.shape[0]):
        inertial += nominal_inertia[joint, j] * inner[j]
    coriolis = 0.0
    for j in range(dq.shape[0]):
        coriolis += nominal_coriolis[joint, j] * dq[j]
    return inertial + coriolis + nominal_gravity[joint]


@kernel(inline=True)
def nfsmc_inner(desired_acceleration, surface_drift, disturbance_estimate, reaching):
    """ddq_d - drift - d_hat - reaching, the acceleration M0 multiplies in eq 33 (one joint)."""
    return desired_acceleration - surface_drift - disturbance_estimate - reaching


@kernel
def controller_workspace(n):
    """Scratch arrays of :func:`controller_step_into`: e, de, ddq_d - drift - d_hat - reaching
    and dtau."""
    return np.empty(n), np.empty(n), np.empty(n), np.empty(n)


@kernel
def controller_step(model, gains, q, dq, desired_position, desired_velocity,
                    desired_acceleration, disturbance_estimate, eta, dt):
    """One control period of eq 41 with the compiled model's M0, C0, G0 (eq 17): see
    :func:`controller_step_with_terms`."""
    nominal_inertia, nominal_coriolis, nominal_gravity = nominal_terms(model, q, dq)
    return controller_step_with_terms(gains, nominal_inertia, nominal_coriolis, nominal_gravity, q, dq,
                                      desired_position, desired_velocity, desired_acceleration,
                                      disturbance_estimate, eta, dt)


@kernel
def controller_step_with_terms(gains, nominal_inertia, nominal_coriolis, nominal_gravity, q, dq,
                               desired_position, desired_velocity, desired_acceleration,
                               disturbance_estimate, eta, dt):
    """One control period of eq 41 given M0(q), C0(q, dq), G0(q) computed by the caller (a URDF
    arm's, :class:`fts_control.core.urdf_model.UrdfArm`): returns (tau, sat(tau), s, eta at the
    next period, whether eta restarted, whether d_hat was refused); see
    :func:`controller_step_into`."""
    n = q.shape[0]
    command, saturated, surface, next_eta = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    restarted, refused = controller_step_into(gains, surface_alphas(gains.surface.delta), nominal_inertia, nominal_coriolis,
                         nominal_gravity, q, dq, desired_position, desired_velocity, desired_acceleration,
                         disturbance_estimate, eta, dt, controller_workspace(n), command, saturated, surface,
                         next_eta)
    return command, saturated, surface, next_eta, restarted, refused


@kernel(inline=True)
def controller_step_into(gains, alphas, nominal_inertia, nominal_coriolis, nominal_gravity, q, dq,
                         desired_position, desired_velocity, desired_acceleration, disturbance_estimate,
                         eta, dt, workspace, command, saturated, surface, next_eta):
    """One control period of eq 41, written into ``command``, ``saturated``, ``surface`` and
    ``next_eta`` (``alphas`` = surface_alphas(delta); ``workspace`` = :func:`controller_workspace`).

    tau is the unsaturated command including the compensation -K4 M0 eta (eq 35); sat(tau) is
    what the actuator applies (eq 11); eta advances over ``dt`` by eq 34 in the configured scheme
    (:func:`~fts_control.core.compensator.auxiliary_step_into`), and restarts from 0 if it is not
    finite. A non-finite or implausible d_hat (from another observer: fts_control's never
    publishes one) is not used: the law runs with d_hat = 0. Returns (eta restarted, d_hat
    refused).
    """
    error, error_rate, inner, excess = workspace
    n = q.shape[0]
    refused = implausible_estimate_joint(nominal_inertia, disturbance_estimate, gains.torque_limit,
                                         gains.estimate_limit) >= 0
    for j in range(n):
        error[j], error_rate[j] = tracking_error(q[j], dq[j], desired_position[j], desired_velocity[j])
        surface[j], drift = sliding_surface_value(error[j], error_rate[j], j, gains.surface, alphas)
        inner[j] = nfsmc_inner(desired_acceleration[j], drift, 0.0 if refused else disturbance_estimate[j],
                               sampled_reaching_law(surface[j], j, gains.reaching, dt))
    for j in range(n):
        command[j] = (nfsmc_torque_value(nominal_inertia, nominal_coriolis, nominal_gravity, dq, inner, j)
                      + compensation_torque_value(nominal_inertia, eta, gains.compensator, j))
    saturate_into(command, gains.torque_limit, saturated)
    if gains.compensator.enabled:
        for j in range(n):
            excess[j] = saturation_excess(command[j], saturated[j])
        mu2 = 1.0 - gains.surface.delta
        auxiliary_step_into(eta, excess, surface, error_rate, gains.compensator, mu2, dt, next_eta)
        for j in range(n):
            if not np.isfinite(next_eta[j]):  # an absurd input: the compensator starts afresh
                for i in range(n):
                    next_eta[i] = 0.0
                return True, refused
    else:
        for j in range(n):
            next_eta[j] = eta[j]
    return False, refused
