"""The drawworks: the travelling block as a speed-controlled drive (issue 19).

The top of the string hangs from the block through the heave compensator: its position (z
down) is the platform heave, plus the block travel, plus the compensator stroke,

    w_top = w_platform - (x_block - x_block0) + stroke,

``x_block`` the block height in its travel range (0 = lowest, up positive) and ``x_block0`` its
height at the static state (``drawworks.initial_position_m``). Without a compensator the top
follows the block rigidly (stroke 0); with the drawworks disabled the block stays at
``x_block0``: the paper's fixed top.

The block follows a velocity command as the speed loop of a drawworks drive does: the command
is held over an output period (the commands of a controller, or the embedded
``drawworks.block_velocity_m_s``) and reached at the drive's acceleration limit, within its
speed limit. The ends of the travel range (a stand: 0 to 30 m) stop the block as a crown and
floor saver does: at every step the velocity is bounded so that braking at the acceleration
limit stops the block on the end (:func:`block_step`), where a command towards that end is
then held at zero. Reaching an end with the command still pushing is warned once per run
(``Simulator``), never an error.

Each time step moves the block at constant acceleration (v0 -> v1 over dt, so that the position
is the trapezoidal x0 + dt (v0 + v1) / 2): ``block_step`` is compiled and called by both the
compiled period loop (stepping.run_steps) and the Python path, so the two move it alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ._jit import njit

# What block_step reports about the ends (the ``hit`` value)
AT_NO_END, AT_LOWER_END, AT_UPPER_END = 0, -1, 1


@dataclass(frozen=True)
class DrawworksLimits:
    """The drive's limits and the travel range (from config ``drawworks``)."""

    enabled: bool
    speed_limit_m_s: float
    acceleration_limit_m_s2: float
    lower_m: float
    upper_m: float
    initial_position_m: float
    block_velocity_m_s: float  # the embedded command

    @classmethod
    def from_config(cls, cfg) -> DrawworksLimits:
        dw = cfg.drawworks
        lo, hi = dw.travel_range_m
        return cls(
            enabled=bool(dw.enabled),
            speed_limit_m_s=float(dw.speed_limit_m_s),
            acceleration_limit_m_s2=float(dw.acceleration_limit_m_s2),
            lower_m=float(lo),
            upper_m=float(hi),
            initial_position_m=float(dw.initial_position_m),
            block_velocity_m_s=float(dw.block_velocity_m_s),
        )


@njit
def _braking_speed(distance_m, v0, dt, a_max):
    """The largest speed v1 >= 0 towards an end ``distance_m`` away at the step start (speed
    ``v0`` towards it) from which the block still stops on the end, braking at ``a_max``: the
    step covers dt (v0 + v1) / 2 and braking from v1 (in steps of a_max dt, trapezoidal: exact)
    v1^2 / (2 a_max); v1 is the positive root of v1^2 / (2 a) + v1 dt / 2 = d - v0 dt / 2."""
    c = distance_m - 0.5 * dt * v0
    if c <= 0.0:
        return 0.0
    h = 0.5 * dt
    return a_max * (math.sqrt(h * h + 2.0 * c / a_max) - h)


@njit
def block_step(x0, v0, command, dt, v_max, a_max, lower, upper):
    """One time step of the block from height ``x0`` and velocity ``v0`` (up positive) with the
    velocity ``command``: (x1, v1, acceleration, hit). The target is the command within the
    speed limit, approached at most ``a_max`` dt per step, and bounded by the braking speed to
    the end it moves towards; the position is clamped to the range (round-off of the last
    braking step, at most a_max dt^2 / 8). ``hit`` is AT_UPPER_END / AT_LOWER_END when the
    block is on that end with the command pushing into it, else AT_NO_END."""
    target = min(max(command, -v_max), v_max)
    dv = a_max * dt
    v1 = min(max(target, v0 - dv), v0 + dv)
    if v1 > 0.0:
        v1 = min(v1, _braking_speed(upper - x0, v0, dt, a_max))
    elif v1 < 0.0:
        v1 = max(v1, -_braking_speed(x0 - lower, -v0, dt, a_max))
    x1 = x0 + 0.5 * dt * (v0 + v1)
    if x1 >= upper:
        x1 = upper
        v1 = 0.0
    elif x1 <= lower:
        x1 = lower
        v1 = 0.0
    hit = AT_NO_END
    if x1 >= upper and target > 0.0:
        hit = AT_UPPER_END
    elif x1 <= lower and target < 0.0:
        hit = AT_LOWER_END
    return x1, v1, (v1 - v0) / dt, hit


def block_at(x0: float, v0: float, acceleration: float, tau_s: float) -> tuple[float, float]:
    """(height, velocity) ``tau_s`` into a step that starts at (x0, v0) with constant
    ``acceleration`` (the substeps of a subdivided step)."""
    return x0 + v0 * tau_s + 0.5 * acceleration * tau_s * tau_s, v0 + acceleration * tau_s


def substep_row(step: tuple, tau_s: float, last: bool) -> tuple[float, float, float]:
    """(height, velocity, acceleration) of the block ``tau_s`` into a time step ``step`` =
    (x0, v0, acceleration, x1, v1, hit) of :func:`block_step`: on its constant-acceleration
    path, and the step's end values exactly on the ``last`` substep (a subdivided step)."""
    x0, v0, acc, x1, v1, _ = step
    x, v = (x1, v1) if last else block_at(x0, v0, acc, tau_s)
    return x, v, acc


def end_name(hit: int) -> str:
    """'upper' or 'lower' for a block_step ``hit``."""
    return "upper" if hit == AT_UPPER_END else "lower"


def end_warning(limits: DrawworksLimits, hit: int, t_s: float, command_m_s: float) -> str:
    """The warning (issued once per end and run) when an end holds the block."""
    end = end_name(hit)
    at = limits.upper_m if hit == AT_UPPER_END else limits.lower_m
    return (
        f"block at the {end} end of its travel ({at:g} m of drawworks.travel_range_m "
        f"[{limits.lower_m:g}, {limits.upper_m:g}]) at t = {t_s:.3f} s with the command "
        f"{command_m_s:g} m/s pushing on: the drawworks holds it there (as a crown / floor "
        "saver does)"
    )
