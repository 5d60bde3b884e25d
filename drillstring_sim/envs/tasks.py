"""The tasks of the Gymnasium environments: what the agent sees, commands and is rewarded for.

A task names the plant inputs the agent commands (its action, in the plant's units), the
surface signals it observes (what a rig measures: :mod:`drillstring_sim.measurements`), the
model outputs that a rig with downhole data would add (``downhole``), the action the first
period runs with (the neutral command: what the reference law commands before its first
sample), and its default reward. Rewards may read the model's outputs (the
bit speed, the WOB): a reward is a training signal computed by the simulation, not something
the agent observes.

``stick_slip`` (``drillstring_sim/StickSlip-v0``): the rotary speed command (rad/s, [0, the
configuration's input limit]); observed: the top-drive speed and the surface torque; reward per
period ``-((bit speed - set-point) / set-point)^2 - command_rate * ((u - u_prev) /
set-point)^2``, the set-point the configuration's ``top_drive.rotary_speed_rad_s``, weights
``{"bit_speed": 1.0, "command_rate": 0.0}``.

``heave_wob`` (``drillstring_sim/HeaveWOB-v0``): the active compensator force (N, up positive,
[-limit, limit]); observed: the MRU heave and heave rate, the compensator stroke and the hook
load; reward per period ``-((WOB - WOB_ref) / WOB_ref)^2 - bounce * [WOB == 0] - stroke *
(excursion into the last stroke_margin_m before a stroke limit, m)^2``, ``WOB_ref`` the
configuration's ``bit_rock.wob_static_n``, weights ``{"wob": 1.0, "bounce": 1.0, "stroke":
10.0}``, margin 0.25 m (the AHC's guard band).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["DOWNHOLE", "TASKS", "Task"]

#: what a rig with downhole data (measurement while drilling) adds to the surface signals
DOWNHOLE: tuple[str, ...] = ("bit_speed_rad_s", "wob_n")


@dataclass(frozen=True)
class Task:
    """One task: its action, observation, neutral first command and reward weights."""

    name: str
    actions: tuple[str, ...]  # plant inputs (StepInputs fields) the agent commands
    observations: tuple[str, ...]  # measurements.MEASUREMENT_KEYS names
    weights: Mapping[str, float]  # the default reward's weights

    def neutral_action(self, cfg: Any) -> list[float]:
        """The command of the first period (what the reference law commands before its first
        sample): the speed the top drive turns at when the session starts (at rest from the
        static state, the set-point from a ``steady_rotation`` start; control/softtorque.py),
        or no active force."""
        out = []
        steady = cfg.numerics.initial_state == "steady_rotation"
        for name in self.actions:
            if name == "rotary_speed_rad_s":
                out.append(float(cfg.top_drive.rotary_speed_rad_s) if steady else 0.0)
            else:
                out.append(0.0)
        return out

    def action_bounds(self, cfg: Any, limits: Mapping[str, float]) -> tuple[list, list]:
        """The action space's bounds: the plant's input ranges (a top drive turns forward)."""
        low, high = [], []
        for name in self.actions:
            limit = float(limits[name])
            low.append(0.0 if name == "rotary_speed_rad_s" else -limit)
            high.append(limit)
        return low, high

    def reward(
        self,
        out: Any,
        action: Any,
        previous: Any,
        cfg: Any,
        weights: Mapping[str, float],
    ) -> float:
        """The default reward of one period (module docstring)."""
        if self.name == "stick_slip":
            ref = float(cfg.top_drive.rotary_speed_rad_s) or 1.0
            err = (float(out.bit_speed_rad_s) - ref) / ref
            rate = (float(action[0]) - float(previous[0])) / ref
            return -weights["bit_speed"] * err * err - weights["command_rate"] * rate * rate
        ref = float(cfg.bit_rock.wob_static_n) or 1.0
        err = (float(out.wob_n) - ref) / ref
        r = -weights["wob"] * err * err
        if float(out.wob_n) <= 0.0:
            r -= weights["bounce"]
        limits = cfg.compensator.stroke_limits_m if cfg.compensator.enabled else None
        if limits is not None:
            margin = 0.25
            s = float(out.stroke_m)
            excursion = max(0.0, s - (limits[1] - margin), (limits[0] + margin) - s)
            r -= weights["stroke"] * excursion * excursion
        return r


TASKS: dict[str, Task] = {
    "stick_slip": Task(
        "stick_slip",
        ("rotary_speed_rad_s",),
        ("top_drive_speed_rad_s", "surface_torque_nm"),
        {"bit_speed": 1.0, "command_rate": 0.0},
    ),
    "heave_wob": Task(
        "heave_wob",
        ("compensator_force_n",),
        ("heave_m", "heave_velocity_m_s", "stroke_m", "hook_load_n"),
        {"wob": 1.0, "bounce": 1.0, "stroke": 10.0},
    ),
}
