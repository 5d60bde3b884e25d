"""What a :class:`~drillstring_sim.model.simulator.Simulator` carries from one step to the next:
the state that ``save_state`` / ``restore_state`` copy whole (the snapshot), kept beside the
simulator that owns it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import inputs as ip

__all__ = ["_State"]


@dataclass
class _State:
    """Everything that evolves; save_state/restore_state copy it whole."""

    t_s: float
    step: int
    d: np.ndarray
    v: np.ndarray
    a: np.ndarray
    stick: bool
    bit_dir: float
    pi_integral: float
    top_angle_rad: float
    shaper: ip.ShaperState  # input reconstruction (applied values, samples, counters)
    damp_band: np.ndarray
    factor: np.ndarray
    stick_column: np.ndarray
    last_refresh_t_s: float
    slow_steps: int
    refreshes: int
    slip_sigma: float = 0.0  # slip-torque slope term of the Newton matrix (rank one)
    # d_n minus its Newmark predictor: the last step's Newton correction, which the next
    # step's predictor extrapolates (Simulator._attempt_args); zero after a subdivided step
    increment: np.ndarray | None = None
    subdivisions: int = 0
    extras: dict = field(default_factory=dict)
    # drilling (issue 19): the hole drilled since the start, the block (drawworks.py)
    drilled_m: float = 0.0
    block_position_m: float = 0.0
    block_velocity_m_s: float = 0.0
    block_command_m_s: float = 0.0
