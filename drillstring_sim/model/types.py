"""The public types of the stepping API (docs/architecture.md "Model stepping API"):
:class:`StepInputs` (what a period is given), :class:`StepOutputs` (what it returns),
:class:`ModelInfo` (what the model is) and :class:`SolverError`. Data only: the simulator
(simulator.py) fills them, the layers above read them (topics.py, the runner, the node, analysis).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .inputs import INPUT_FIELDS

__all__ = ["INPUT_FIELDS", "ModelInfo", "SolverError", "StepInputs", "StepOutputs"]


class SolverError(RuntimeError):
    """A time step did not converge, even subdivided, or the state became non-finite; the
    message names the time, the largest residual and the state (bit, WOB, stroke, inputs).

    ``physical``: what the string was doing, in physical words, the quantities furthest beyond
    their limits (model/envelope.py; the message starts with it); ``advice``: what the user can
    do (restore, reset, which input to change). Empty when the raiser gives none."""

    def __init__(self, message: str, t_s: float, physical: str = "", advice: str = "") -> None:
        super().__init__(message)
        self.t_s = t_s
        self.physical = physical
        self.advice = advice


@dataclass
class StepInputs:
    """Inputs for one output period (REP-103 meaning; None = the config's embedded value)."""

    heave_m: float | None = None
    drift_x_m: float | None = None
    drift_y_m: float | None = None
    rotary_speed_rad_s: float | None = None
    compensator_force_n: float | None = None
    block_velocity_m_s: float | None = None  # drawworks command, up positive (drawworks.py)


@dataclass
class StepOutputs:
    """Outputs at the end of one output period (see docs/architecture.md)."""

    t_s: float
    wob_n: float
    bit_torque_nm: float
    bit_angle_rad: float
    bit_speed_rad_s: float
    bit_twist_rad: float
    top_tension_n: float
    top_torque_nm: float
    top_displacement_m: float
    stroke_m: float
    heave_m: float
    drift_x_m: float
    drift_y_m: float
    rotary_speed_cmd_rad_s: float
    compensator_force_cmd_n: float
    rotary_speed_rad_s: float
    lateral_z_m: np.ndarray
    lateral_u_m: np.ndarray
    lateral_v_m: np.ndarray
    mid_seawater_u_m: float
    mid_seawater_v_m: float
    mid_seawater_u_speed_m_s: float
    monitor_speed_rad_s: float
    monitor_twist_rad: float
    contact_nodes: int
    contact_force_max_n: float
    wall_torque_nm: float
    hole_lateral_max_m: float  # largest radial displacement below the mudline
    hole_lateral_max_depth_m: float  # where it is
    # drilling (issue 19): period means of the cut, depths from the rig floor (z = 0)
    rop_m_s: float  # rate of penetration: hole deepened over the period / period
    depth_of_cut_m: float  # per bit revolution over the period (0: the bit did not turn)
    mse_pa: float  # Teale's mechanical specific energy at the bit (0: nothing was cut)
    bit_depth_m: float
    hole_depth_m: float  # the rock surface under the bit
    block_position_m: float  # block height in its travel range (0 = lowest)
    block_velocity_m_s: float  # up positive
    block_velocity_cmd_m_s: float  # the command that drove the period (an applied input)
    block_end_stop: bool  # an end of the travel held the block against its command
    stick: bool
    bounce: bool
    reverse: bool
    stroke_limit_hit: bool
    newton_iterations_max: int
    newton_iterations_mean: float
    steps: int
    inputs_limited: int  # inputs whose slew limit acted in this period (model/inputs.py)
    inputs_limited_total: int  # the same, summed over the run
    step_subdivisions: int  # time steps of this period re-solved subdivided
    warnings: tuple[str, ...]  # every warning of the run so far (inputs, validity), each once


@dataclass(frozen=True)
class ModelInfo:
    """What the model is: sizes, static operating point, frequencies and damping."""

    dofs: int
    n_elements: int
    n_nodes: int
    node_z_m: np.ndarray
    seawater_node_z_m: np.ndarray
    hook_load_static_n: float
    bit_position_static_m: float
    static_iterations: int
    frequencies_hz: dict[str, list[float]]
    rayleigh: dict[str, dict[str, float]]
    fluid_drag_torque_nm: float
    compensator_stiffness_n_m: float
    wave_length_m: float
    dt_s: float
    output_period_s: float
    steps_per_output: int
    backend: str
