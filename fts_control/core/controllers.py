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

from .compensator import auxiliary_rate, compensation_torque, saturation_excess
from .functions import saturate, sig
from .jit import kernel
from .linalg import matvec
from .models import nominal_terms
from .observers import switching
from .surfaces import sliding_surface, tracking_error

ReachingGains = namedtuple("ReachingGains", "k1 k2 k3 omega1 omega2 boundary_layer")
ReachingGains.__doc__ = """Reaching law of eq 33: K1, K2, K3 = diag(k1), diag(k2), diag(k3)
(per joint, >= 0), omega1 > 1, 0 < omega2 < 1. boundary_layer: 0 for sign(s) as printed, > 0
for sat(s / width) (chattering reduction, not in the paper)."""

ControllerGains = namedtuple("ControllerGains", "surface reaching compensator torque_limit")
ControllerGains.__doc__ = """surface: SurfaceGains; reaching: ReachingGains; compensator:
CompensatorGains; torque_limit: per-joint tau_max [N m] of the actuator (eq 11)."""


@kernel
def reaching_law(surface, gains):
    """K1 Sig^w1(s) + K2 Sig^w2(s) + K3 sign(s) (eq 33)."""
    return (
        gains.k1 * sig(surface, gains.omega1)
        + gains.k2 * sig(surface, gains.omega2)
        + gains.k3 * switching(surface, gains.boundary_layer)
    )


@kernel
def nfsmc_torque(nominal_inertia, nominal_coriolis, nominal_gravity, dq,
                 desired_acceleration, surface_drift, disturbance_estimate, reaching):
    """tau = M0 (ddq_d - drift - d_hat - reaching) + C0 dq + G0 (eq 33; eq 54 for controller 2)."""
    return (
        matvec(nominal_inertia, desired_acceleration - surface_drift - disturbance_estimate - reaching)
        + matvec(nominal_coriolis, dq)
        + nominal_gravity
    )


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
    next period).

    tau is the unsaturated command including the compensation -K4 M0 eta (eq 35); sat(tau) is
    what the actuator applies (eq 11); eta advances by explicit Euler on eq 34.
    """
    error, error_rate = tracking_error(q, dq, desired_position, desired_velocity)
    surface, drift = sliding_surface(error, error_rate, gains.surface)
    command = nfsmc_torque(
        nominal_inertia, nominal_coriolis, nominal_gravity, dq, desired_acceleration, drift,
        disturbance_estimate, reaching_law(surface, gains.reaching),
    ) + compensation_torque(nominal_inertia, eta, gains.compensator)
    saturated = saturate(command, gains.torque_limit)
    next_eta = eta
    if gains.compensator.enabled:
        excess = saturation_excess(command, saturated)
        mu2 = 1.0 - gains.surface.delta
        next_eta = eta + dt * auxiliary_rate(eta, excess, surface, error_rate, gains.compensator, mu2)
    return command, saturated, surface, next_eta
