"""Bit-rock interaction: weight on bit and Karnopp stick-slip torque (eq 45, A29-A30,
MODEL_NOTES.md §9).

WOB (A30 with its cases put right): W_b = max(0, W_b0 + k_c (w_bit - w_b0)), z down, so that the
bit pushing further into the rock raises the WOB; W_b = 0 is bit bounce.

Torque on bit (eq 45 with the stick and slip torques put right):
* slip, |phi_dot| >= V_d: T_b = mu(phi_dot) R_b W_b sign(phi_dot),
  mu = mu_c + (mu_s - mu_c) exp(-gamma |phi_dot|) (A29);
* stick, |phi_dot| < V_d: T_b is the torque needed to hold the bit, as long as it stays within
  T_0 = mu_s R_b W_b; beyond it the bit breaks away.

V_d = 1e-6 rad/s is far below what a finite step resolves, so the stick phase is a constraint
(bit speed held at zero) entered when the speed changes sign within a step, and left when the
holding torque exceeds T_0 (integrator.py).
"""

from __future__ import annotations

import math

from ._jit import njit


@njit
def weight_on_bit(w_bit_m, w_bit_static_m, wob_static_n, rock_stiffness_n_m):
    """A30 corrected: (W_b, dW_b/dw_bit)."""
    wob = wob_static_n + rock_stiffness_n_m * (w_bit_m - w_bit_static_m)
    if wob <= 0.0:
        return 0.0, 0.0
    return wob, rock_stiffness_n_m


def friction_coefficient(
    speed_rad_s: float, mu_static: float, mu_coulomb: float, decay_s_rad: float
) -> float:
    """A29: mu = mu_c + (mu_s - mu_c) exp(-gamma |phi_dot|) (the reference form; the model's
    kernel :func:`slip_torque` evaluates it inline with its slope, so this is not compiled)."""
    return mu_coulomb + (mu_static - mu_coulomb) * math.exp(-decay_s_rad * abs(speed_rad_s))


@njit
def slip_torque(speed_rad_s, direction, wob_n, radius_m, mu_static, mu_coulomb, decay_s_rad):
    """Eq 45 slip branch, one-sided in the slip direction ``direction`` (+1 or -1): with
    s = direction * phi_dot the slip speed, T_b = direction mu(s) R_b W_b; returns
    (T_b, dT_b/dphi_dot).

    mu(s) is A29 for s >= 0 and its tangent line mu_s - (mu_s - mu_c) gamma s for s < 0, which
    a Newton iterate reaches only on its way to the stick test (the step is then re-solved
    stuck). A29 evaluated at |phi_dot| has a cusp at phi_dot = 0 that the slope in the Newton
    matrix cannot follow; the continuation is C1 and monotone, so the slope is exact and the
    iterates are pushed back toward s = 0 (MODEL_NOTES.md §9, docs/model.md)."""
    s = direction * speed_rad_s
    drop = mu_static - mu_coulomb
    if s >= 0.0:
        e = math.exp(-decay_s_rad * s)
        mu = mu_coulomb + drop * e
        dmu = -drop * decay_s_rad * e
    else:
        mu = mu_static - drop * decay_s_rad * s
        dmu = -drop * decay_s_rad
    # dT/dphi_dot = direction * dmu/ds * direction * R_b W_b = dmu/ds R_b W_b
    return direction * mu * radius_m * wob_n, dmu * radius_m * wob_n


@njit
def static_torque_limit(wob_n: float, radius_m: float, mu_static: float) -> float:
    """Eq 45: T_0 = mu_s R_b W_b, the largest torque the rock holds in stick."""
    return mu_static * radius_m * wob_n


@njit
def karnopp_switch(
    stick, bit_dir, bit_speed, hold_torque, wob_n, radius_m, mu_static, stick_velocity
):
    """Eq 45's switching after a step solved with the bit in ``stick`` (slipping in ``bit_dir``
    otherwise): (keep, stick, bit_dir). ``keep``: the solved step stands; else it is solved
    again with the returned flags: a slipping bit whose speed reached zero within the step
    (``bit_speed * bit_dir <= stick_velocity``) is held, a held bit whose holding torque
    exceeds T_0 breaks away against it. Simulator._solve_step and stepping.run_steps decide
    with this, so the Python path and the compiled one switch alike."""
    if not stick:
        if bit_speed * bit_dir <= stick_velocity:
            return False, True, bit_dir
        return True, False, bit_dir
    if abs(hold_torque) > static_torque_limit(wob_n, radius_m, mu_static):
        return False, False, (-1.0 if hold_torque > 0.0 else 1.0)
    return True, True, bit_dir
