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


@njit
def friction_coefficient(speed_rad_s, mu_static, mu_coulomb, decay_s_rad):
    """A29: mu = mu_c + (mu_s - mu_c) exp(-gamma |phi_dot|)."""
    return mu_coulomb + (mu_static - mu_coulomb) * math.exp(-decay_s_rad * abs(speed_rad_s))


@njit
def slip_torque(speed_rad_s, direction, wob_n, radius_m, mu_static, mu_coulomb, decay_s_rad):
    """Eq 45 slip branch: T_b = mu(phi_dot) R_b W_b in the slip direction (+1 or -1);
    returns (T_b, dT_b/dphi_dot)."""
    mu = friction_coefficient(speed_rad_s, mu_static, mu_coulomb, decay_s_rad)
    torque = direction * mu * radius_m * wob_n
    dmu = -(mu_static - mu_coulomb) * decay_s_rad * math.exp(-decay_s_rad * abs(speed_rad_s))
    return torque, dmu * radius_m * wob_n


def static_torque_limit(wob_n: float, radius_m: float, mu_static: float) -> float:
    """Eq 45: T_0 = mu_s R_b W_b, the largest torque the rock holds in stick."""
    return mu_static * radius_m * wob_n
