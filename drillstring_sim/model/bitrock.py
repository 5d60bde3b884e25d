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

A moving rock surface (issue 19, docs/model.md "Drilling ahead"). A30 is the bit-rock spring
against a rock surface z_r (z down), W_b = max(0, k_c (w_bit - z_r)), with the paper's fixed
z_r = w_b0 - W_b0 / k_c. The kernels keep A30's form W_b0 + k_c (w_bit - w_ref) with
w_ref = w_b0 + (hole drilled since the start), so that a rock that does not move (penetration
``none``) gives the paper's law to the bit. ``penetration.model: detournay`` advances z_r with
the rate-independent cutting law of Detournay & Defourny (1992) with its contact threshold:

    ROP = omega (W_b - W_f)+ / (2 pi a S)   for omega > 0, 0 in stick and reverse rotation,

S = zeta epsilon the drilling strength, W_f the contact (wear-flat) force, a = R_b the bit
radius; the depth of cut per revolution is d = (W_b - W_f)+ / (a S). The rock surface is held
during a time step and advanced after it from the accepted state (:func:`cut_step`).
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


@njit
def penetration_rate(speed_rad_s, wob_n, rop_gain, contact_wob_n):
    """The cutting law (Detournay & Defourny 1992): ROP = omega (W_b - W_f)+ / (2 pi a S)
    (m/s) with ``rop_gain`` = 1 / (2 pi a S); 0 when the bit does not turn forward
    (``speed_rad_s`` <= 0: stick, reverse) or W_b <= W_f (the bit rubs, cuts nothing)."""
    if speed_rad_s <= 0.0:
        return 0.0
    excess = wob_n - contact_wob_n
    if excess <= 0.0:
        return 0.0
    return rop_gain * speed_rad_s * excess


def rop_gain(bit_radius_m: float, drilling_strength_pa: float) -> float:
    """1 / (2 pi a S) (m/s per rad/s per N) of :func:`penetration_rate`."""
    return 1.0 / (2.0 * math.pi * bit_radius_m * drilling_strength_pa)


def depth_of_cut(
    wob_n: float, bit_radius_m: float, drilling_strength_pa: float, contact_wob_n: float
) -> float:
    """Depth of cut per revolution of the cutting law, d = (W_b - W_f)+ / (a S) (m)."""
    return max(wob_n - contact_wob_n, 0.0) / (bit_radius_m * drilling_strength_pa)


def mechanical_specific_energy(
    wob_mean_n: float, rotary_work_j: float, depth_m: float, bit_radius_m: float
) -> float:
    """Teale's mechanical specific energy over an interval in which the bit drilled
    ``depth_m`` (> 0): MSE = W/A + 2 pi N T / (A ROP), written with the interval's mean WOB and
    the rotary work it took, int T omega dt = 2 pi N T times the interval, over the volume
    A ROP times the interval: MSE = W/A + work / (A depth) (Pa), A = pi a^2."""
    area = math.pi * bit_radius_m * bit_radius_m
    return wob_mean_n / area + rotary_work_j / (area * depth_m)


@njit
def cut_step(
    w_bit_m,
    speed_rad_s,
    stick,
    bit_dir,
    w_ref_m,
    wob_static_n,
    rock_stiffness_n_m,
    radius_m,
    mu_static,
    mu_coulomb,
    decay_s_rad,
    rop_gain_,
    contact_wob_n,
    dt,
):
    """What one accepted time step of length ``dt`` cut: (depth the rock surface advances (m),
    forward bit rotation (rad), rotary work on the rock (J), WOB (N)), all from the accepted
    state: W_b of A30 at the bit position ``w_bit_m`` against ``w_ref_m`` (the rock surface of
    the step), the cutting law at the step-end bit speed, the work T_b omega of the slip torque
    of eq 45 (a stuck bit does no work). An explicit update of the rock surface: its relaxation
    rate omega k_c / (2 pi a S) (about 3 1/s here) is far below 1/dt, and a steady state
    (constant speed and WOB) is exact (docs/model.md "Drilling ahead")."""
    wob, _ = weight_on_bit(w_bit_m, w_ref_m, wob_static_n, rock_stiffness_n_m)
    rate = penetration_rate(speed_rad_s, wob, rop_gain_, contact_wob_n)
    forward = speed_rad_s * dt if speed_rad_s > 0.0 else 0.0
    work = 0.0
    if not stick:
        tb, _ = slip_torque(speed_rad_s, bit_dir, wob, radius_m, mu_static, mu_coulomb, decay_s_rad)
        p = tb * speed_rad_s
        if p > 0.0:
            work = p * dt
    return rate * dt, forward, work, wob
