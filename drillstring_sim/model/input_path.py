"""The input path of the simulator: how each input moves over an output period.

Every input (platform heave and drift, rotary speed, compensator force; rows in the order of
``inputs.INPUT_FIELDS``) follows, within a period, either its **embedded** path, the
configuration's motion evaluated analytically at every step (the heave and drift of eqs 40-41,
the rotary speed's ramp, no compensator force), or, when a controller gave it, the **planned**
line of the reconstruction (inputs.py: the rate-limited first-order hold). The path is encoded
as a mode and a parameter row per input (stepping.py ``KIN_*``), which
``stepping.input_kinematics`` evaluates, in the compiled stepping loop and in the Python path
alike. :class:`InputPath` holds the embedded encoding and the period's (the arrays the compiled
loop reads), turns a :class:`~.types.StepInputs` into the period's plan, checks an active
compensator force for plausibility (a warning, once) and, at the period's end, lets the
reconstruction state follow the embedded inputs.

The drawworks command (issue 19, drawworks.py) is not reconstructed: the block's drive ramps
to it at its own acceleration limit. :meth:`InputPath.block_command` takes the period's command
(a controller's, else the embedded ``drawworks.block_velocity_m_s``) and checks it; the row
IN_BLOCK of the path stays KIN_ZERO (stepping.block_kinematics writes the block's travel).
"""

from __future__ import annotations

import math

import numpy as np

from . import drawworks as dwk
from . import inputs as ip
from . import stepping as stp
from .inputs import INPUT_FIELDS
from .types import StepInputs


def embedded_path(cfg) -> tuple[np.ndarray, np.ndarray]:
    """The inputs' path without a controller (stepping.input_kinematics modes and
    parameters): the heave and drift of the embedded motion (eqs 40-41), the rotary speed
    of the configured ramp, no compensator force."""
    pf = cfg.platform
    dr, hv = pf.drift, pf.heave
    td = cfg.top_drive
    drift = (dr.mean_m, dr.amplitude_m, dr.period_s, dr.phase_rad)
    rows = (
        (stp.KIN_HEAVE, (hv.amplitude_m, hv.period_s, hv.phase_rad)),
        (stp.KIN_DRIFT, (*drift, math.cos(dr.direction_rad))),
        (stp.KIN_DRIFT, (*drift, math.sin(dr.direction_rad))),
        (stp.KIN_RAMP, (td.rotary_speed_rad_s, td.ramp_time_s)),
        (stp.KIN_ZERO, ()),
        (stp.KIN_ZERO, ()),  # the block travel: stepping.block_kinematics writes it
    )
    mode = np.empty(stp.N_IN, dtype=np.int64)
    par = np.zeros((stp.N_IN, stp.N_KIN_PAR))
    for f, (m, values) in enumerate(rows):
        mode[f] = m
        par[f, : len(values)] = values
    return mode, par


class InputPath:
    """The embedded path of a configuration and the path of the coming period.

    ``mode`` and ``par`` are the period's path: the arrays that the compiled stepping loop
    (stepping.run_steps) and ``Simulator._kin_at`` read, rewritten in place by
    :meth:`set_period` (never replaced)."""

    def __init__(
        self,
        cfg,
        limits: ip.InputLimits,
        period_s: float,
        k_gas_n_m: float,
        string_stiffness_n_m: float,
    ) -> None:
        self.embedded_mode, self.embedded_par = embedded_path(cfg)
        self.mode = self.embedded_mode.copy()
        self.par = self.embedded_par.copy()
        self._limits = limits
        self._period_s = period_s
        self._compensator = cfg.compensator.enabled
        self._k_gas_n_m = k_gas_n_m
        self._string_stiffness_n_m = string_stiffness_n_m
        self._wob_static_n = cfg.bit_rock.wob_static_n
        self.drawworks = dwk.DrawworksLimits.from_config(cfg)

    def embedded_inputs(self, t_s: float) -> StepInputs:
        """The config's platform motion (eqs 40-41), rotary speed and block velocity command
        (none without the drawworks) at ``t_s``."""
        kin = np.empty((stp.N_IN, 3))
        stp.input_kinematics(t_s, self.embedded_mode, self.embedded_par, kin)
        values = kin[: len(INPUT_FIELDS), 0].tolist()
        dw = self.drawworks
        return StepInputs(
            **dict(zip(INPUT_FIELDS, values, strict=True)),
            block_velocity_m_s=dw.block_velocity_m_s if dw.enabled else None,
        )

    def block_command(
        self, inputs: StepInputs | None, shaper: ip.ShaperState, current_m_s: float
    ) -> tuple[float, int]:
        """The block velocity command of the coming period (held over it, drawworks.py) and
        whether the period counts as input-limited (1, else 0): a controller's command, else
        the embedded ``drawworks.block_velocity_m_s``. A command that is not a finite number is
        refused (warned once; the block keeps ``current_m_s``), one beyond the drive's speed
        limit is warned once and driven at the limit (counted as limited, in ``shaper``'s run
        total too); with the drawworks disabled a command is warned about once and ignored."""
        dw = self.drawworks
        value = None if inputs is None else inputs.block_velocity_m_s
        if value is None:
            if not dw.enabled:
                return current_m_s, 0
            cmd = dw.block_velocity_m_s
        else:
            try:
                cmd = float(value)
            except (TypeError, ValueError):
                cmd = math.nan
            if not math.isfinite(cmd):
                ip.warn_once(
                    shaper,
                    "block:not_finite",
                    f"block velocity command {value!r} is not a finite number: refused, the "
                    f"block keeps its command of {current_m_s:g} m/s",
                )
                return current_m_s, 0
            if not dw.enabled:
                if cmd != 0.0:
                    ip.warn_once(
                        shaper,
                        "block:disabled",
                        "block velocity command ignored: drawworks.enabled is false (the "
                        "paper's fixed top)",
                    )
                return current_m_s, 0
        if abs(cmd) > dw.speed_limit_m_s:
            ip.warn_once(
                shaper,
                "block:speed",
                f"block velocity command {cmd:g} m/s is beyond the drive's speed limit "
                f"(drawworks.speed_limit_m_s = {dw.speed_limit_m_s:g} m/s): driven at the limit",
            )
            shaper.limited_total += 1
            return cmd, 1
        return cmd, 0

    def plan(
        self, inputs: StepInputs | None, shaper: ip.ShaperState, t_s: float
    ) -> ip.PeriodPlan | None:
        """The reconstructed path of the controller inputs over the period from ``t_s``
        (inputs.plan_period, which advances ``shaper``); None when no input is given."""
        if inputs is None:
            return None
        samples = {}
        for name in INPUT_FIELDS:
            val = getattr(inputs, name)
            if val is not None:
                samples[name] = float(val)
        if not samples:
            return None
        force = samples.get("compensator_force_n")
        if force is not None and force != 0.0:
            self._check_force(shaper, force)
        return ip.plan_period(shaper, self._limits, t_s, self._period_s, samples)

    def _check_force(self, shaper: ip.ShaperState, force_n: float) -> None:
        if not self._compensator:
            ip.warn_once(
                shaper,
                "force:disabled",
                "compensator force command ignored: compensator.enabled is false",
            )
            return
        stroke = ip.steady_stroke_m(
            force_n, self._k_gas_n_m, self._string_stiffness_n_m, self._wob_static_n
        )
        lim = self._limits.plausible_stroke_m
        if stroke > lim:
            ip.warn_once(
                shaper,
                "force:stroke",
                f"compensator force command {force_n:g} N would move the stroke by "
                f"{stroke:.3g} m in steady state, more than a compensator of "
                f"+/-{lim:g} m stroke allows (inputs.plausible_stroke_m)",
            )

    def set_period(self, plan: ip.PeriodPlan | None) -> None:
        """The input path of the coming period (stepping.input_kinematics): a controller input
        with a plan follows its line (inputs.py), the others their embedded path."""
        mode, par = self.mode, self.par
        mode[:] = self.embedded_mode
        par[:] = self.embedded_par
        if plan is None:
            return
        for f, name in enumerate(INPUT_FIELDS):
            rate = plan.rate.get(name)
            if rate is not None:
                mode[f] = stp.KIN_PLAN
                par[f, 0] = plan.start[name]
                par[f, 1] = rate
                par[f, 2] = plan.t0_s

    @staticmethod
    def end_period(shaper: ip.ShaperState, kin: np.ndarray, plan: ip.PeriodPlan | None) -> None:
        """At the period's end (``kin``: the last step's input kinematics): the inputs that
        followed their embedded path leave their value and rate in the reconstruction state,
        from which a controller's first sample then starts."""
        for f, name in enumerate(INPUT_FIELDS):
            if plan is None or name not in plan.rate:  # embedded: follow it
                shaper.value[name] = float(kin[f, 0])
                shaper.rate[name] = float(kin[f, 1])
