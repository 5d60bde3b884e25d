"""Top drive: an inertia driven by a PI speed controller with a torque limit.

MODEL_NOTES.md §6: the paper prescribes the rotary speed (theta_top = integral of Omega dt); the
``prescribed`` mode does that. The ``pi`` mode is what drilling-control users expect beside it:
T_motor = sat(k_p e + k_i z), e = Omega_cmd - theta_dot_top, z = integral of e dt, with
conditional integration (no wind-up while saturated).
"""

from __future__ import annotations

from ._jit import njit


@njit
def pi_torque(speed_cmd_rad_s, speed_rad_s, integral_rad, dt_s, kp, ki, limit_nm):
    """Motor torque, its derivative with respect to the top speed, and the updated integral."""
    err = speed_cmd_rad_s - speed_rad_s
    z = integral_rad + err * dt_s
    torque = kp * err + ki * z
    if torque > limit_nm:
        return limit_nm, 0.0, integral_rad
    if torque < -limit_nm:
        return -limit_nm, 0.0, integral_rad
    return torque, -(kp + ki * dt_s), z
