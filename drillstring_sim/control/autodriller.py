"""The auto-driller: feed the string off the drawworks to hold a WOB, an ROP or a torque.

A rig's auto-driller commands the drawworks (here the block velocity, up positive, on
``drawworks/block_velocity_cmd``) from what the rig measures at surface: the hook load, the
block position and velocity (drawworks encoder), the surface torque and the top-drive speed.
Three modes, each a PI whose output is a feed velocity ``f`` (down positive, ``f = -v_block``):

- **WOB**: the surface WOB ``W_s = H_tare - H`` (the hook load tared off bottom minus the hook
  load now, what the driller's weight indicator shows) to its set-point;
- **ROP**: the feed rate ``-v_block`` to an ROP ceiling;
- **torque**: the surface torque to a torque ceiling;

and the smallest (most cautious) feed is applied: ``f = min(f_wob, f_rop, f_torque)``, then a
feed-velocity ceiling, an acceleration limit and the block's travel envelope. The modes not in
charge track the applied feed by back-calculation (Astrom & Hagglund: ``I += dt (k_i e +
(f - f_i) / T_t)``), so none winds up and the one whose error changes sign takes over without a
bump: that is the override (selector) control of a rig's auto-driller. Every measured signal is
averaged over ``averaging_window_s`` (a moving average over the heave period on a floater: the
heave-averaged WOB, with zeros at the heave frequency; else over the stick-slip period).

The WOB loop's plant is an integrator: with the bit on bottom the WOB grows at
``dW/dt = k_h (f - ROP)``, ``k_h`` the hoisting stiffness (string in series with the
compensator's gas spring, ``tuning.axial_properties``). The PI with set-point weight ``b``,
``f = k_p (b r - W) + k_i int(r - W)``, places the closed loop's poles at
``s^2 + 2 zeta w_n s + w_n^2`` with ``k_p = 2 zeta w_n / k_h``, ``k_i = w_n^2 / k_h``, and
``w_n = 2 pi / (n T_avg)``: ``n`` averaging windows per natural period, so the averaging's lag
(half a window) costs little phase. The torque loop assumes the largest torque-per-WOB a bit
gives (friction coefficient 1 at the bit radius, the bit's nameplate): its gains are the WOB
loop's divided by ``R_b``, so it is never faster than designed. No rock parameter enters.

The **tare** is part of the procedure (``phase``): ``pickup`` (hoist until the averaged hook load
stops rising: the bit is off bottom; then a clearance), ``settle``, ``tare`` (average the hook
load and the surface torque off bottom), ``approach`` (lower fast to just above where the bit
came off), ``tag`` (lower slowly until the WOB shows), then ``drill``. A ``drilloff`` phase
locks the block (the rig's drill-off test) for a given time; ``stand_drilled`` holds the block
at the lower end of its travel; ``fault`` holds it when the procedure cannot go on (no room to
pick up off bottom): the reason is in ``fault_reason``.

Measurements: ``hook_load_n``, ``block_position_m`` (height in the travel range, 0 = lowest),
``block_velocity_m_s`` (up positive), ``surface_torque_nm``, ``top_drive_speed_rad_s``.
Command: ``block_velocity_cmd_m_s`` (up positive).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from .base import SampledController
from .discrete import MovingAverage, RateLimiter, clamp
from .tuning import (
    AxialProperties,
    DrawworksProperties,
    TorsionalProperties,
    axial_properties,
    drawworks_properties,
    heave_period_s,
    torsional_properties,
)

__all__ = [
    "ARRAY_PARAMETERS",
    "BOOL_PARAMETERS",
    "MODES",
    "PARAMETERS",
    "PHASES",
    "WRITABLE_PARAMETERS",
    "AutoDriller",
    "AutoDrillerGains",
    "Procedure",
    "Setpoints",
    "from_parameters",
    "parameter_values",
    "schedule_from_lists",
    "setpoints_from_parameters",
]

MODES = ("wob", "rop", "torque")
PHASES = (
    "pickup",
    "settle",
    "tare",
    "approach",
    "tag",
    "drill",
    "drilloff",
    "stand_drilled",
    "fault",
)
#: the phases in which the PIs are in charge
DRILLING = ("drill",)


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def _non_negative(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True)
class AutoDrillerGains:
    """Gains and limits of :class:`AutoDriller` (SI units; feed = down positive)."""

    hoisting_stiffness_n_m: float  # k_h: the WOB loop's plant gain
    averaging_window_s: float  # T_avg of every measured signal
    tag_window_s: float  # the average that finds bottom (the hanging string's axial period)
    natural_frequency_rad_s: float  # w_n of the WOB loop
    wob_kp: float  # m/s per N
    wob_ki: float  # m/s^2 per N
    torque_kp: float  # m/s per N m
    torque_ki: float  # m/s^2 per N m
    rop_kp: float  # -
    rop_ki: float  # 1/s
    setpoint_weight: float  # b of the proportional terms
    feed_velocity_max_m_s: float  # ceiling of the feed (down)
    hoist_velocity_max_m_s: float  # the most a mode may hoist while drilling (up)
    acceleration_max_m_s2: float  # of the block velocity command
    speed_limit_m_s: float  # the drawworks' (never exceeded)
    travel_range_m: tuple[float, float]  # block height
    end_margin_m: float  # the block stops this far inside its travel range

    def __post_init__(self) -> None:
        for name in (
            "hoisting_stiffness_n_m",
            "averaging_window_s",
            "tag_window_s",
            "natural_frequency_rad_s",
            "feed_velocity_max_m_s",
            "acceleration_max_m_s2",
            "speed_limit_m_s",
        ):
            _positive(name, getattr(self, name))
        for name in (
            "wob_kp",
            "wob_ki",
            "torque_kp",
            "torque_ki",
            "rop_kp",
            "rop_ki",
            "hoist_velocity_max_m_s",
            "end_margin_m",
        ):
            _non_negative(name, getattr(self, name))
        if not 0.0 <= self.setpoint_weight <= 1.0:
            raise ValueError(f"setpoint_weight must be in [0, 1], got {self.setpoint_weight!r}")
        for name in ("feed_velocity_max_m_s", "hoist_velocity_max_m_s"):
            if getattr(self, name) > self.speed_limit_m_s:
                raise ValueError(
                    f"{name} {getattr(self, name)!r} m/s exceeds the drawworks' speed limit "
                    f"{self.speed_limit_m_s!r} m/s"
                )
        low, high = self.travel_range_m
        if not low + 2.0 * self.end_margin_m < high:
            raise ValueError(
                f"travel_range_m {self.travel_range_m!r} leaves no room inside the end margin "
                f"{self.end_margin_m!r} m"
            )

    @classmethod
    def tuned(
        cls,
        axial: AxialProperties,
        drawworks: DrawworksProperties,
        torsional: TorsionalProperties,
        heave_period_s: float | None,
        bit_radius_m: float,
        *,
        bandwidth_periods: float = 10.0,
        damping_ratio: float = 1.0,
        setpoint_weight: float = 0.5,
        feed_velocity_max_m_s: float = 0.1,
        hoist_velocity_max_m_s: float = 0.1,
        acceleration_max_m_s2: float = 0.05,
        end_margin_m: float = 0.25,
        compensator_stiffness_factor: float = 1.0,
    ) -> AutoDrillerGains:
        """Gains from the configuration's string, compensator, sea state and drawworks.

        ``T_avg`` = the heave period when the platform heaves, else the longer of the first
        torsional (stick-slip) and axial periods; bottom is tagged on the average over the
        hanging string's slowest axial period (or the heave period, the longer);
        ``w_n = 2 pi / (bandwidth_periods T_avg)``;
        WOB PI ``k_p = 2 zeta w_n / k_h``, ``k_i = w_n^2 / k_h``; torque PI the same over the
        bit radius; ROP PI ``k_p = 0.5``, ``k_i = w_n``. The acceleration limit is the smaller of
        ``acceleration_max_m_s2`` and the drawworks'. ``compensator_stiffness_factor`` scales
        the gas spring in ``k_h`` (an active compensator's position loop stiffens it: with
        ahc_node at ``position_stiffness_factor`` p it is 1 + p).
        """
        _positive("bandwidth_periods", bandwidth_periods)
        _positive("damping_ratio", damping_ratio)
        _positive("bit_radius_m", bit_radius_m)
        if heave_period_s is not None:
            window = float(heave_period_s)
        else:
            window = max(torsional.first_mode_period_s, axial.first_mode_period_s)
        _positive("compensator_stiffness_factor", compensator_stiffness_factor)
        w_n = 2.0 * math.pi / (bandwidth_periods * window)
        if axial.compensator_stiffness_n_m is None:
            k_h = axial.string_stiffness_n_m
        else:
            k_comp = compensator_stiffness_factor * axial.compensator_stiffness_n_m
            k_h = 1.0 / (1.0 / axial.string_stiffness_n_m + 1.0 / k_comp)
        kp = 2.0 * damping_ratio * w_n / k_h
        ki = w_n * w_n / k_h
        return cls(
            hoisting_stiffness_n_m=k_h,
            averaging_window_s=window,
            # bottom is found on the average that removes the ringing of the hanging string
            # (and the heave)
            tag_window_s=max(axial.hanging_period_s, heave_period_s or 0.0),
            natural_frequency_rad_s=w_n,
            wob_kp=kp,
            wob_ki=ki,
            torque_kp=kp / bit_radius_m,
            torque_ki=ki / bit_radius_m,
            rop_kp=0.5,
            rop_ki=w_n,
            setpoint_weight=setpoint_weight,
            feed_velocity_max_m_s=feed_velocity_max_m_s,
            hoist_velocity_max_m_s=hoist_velocity_max_m_s,
            acceleration_max_m_s2=min(acceleration_max_m_s2, drawworks.acceleration_max_m_s2),
            speed_limit_m_s=drawworks.speed_max_m_s,
            travel_range_m=drawworks.travel_range_m,
            end_margin_m=end_margin_m,
        )


@dataclass(frozen=True)
class Procedure:
    """The tare procedure (pick up, tare, set down) and the drill-off test (SI units)."""

    pickup_velocity_m_s: float = 0.1  # hoisting off bottom (also the approach speed)
    pickup_clearance_m: float = 0.5  # further hoist once off bottom
    offbottom_slope_fraction: float = 0.1  # off bottom: hook-load rise < this x k_h x v_pickup
    settle_s: float = 0.0  # hold before the tare; 0: one window (off bottom: see _tare_time)
    tare_s: float = 0.0  # tare average; 0: two windows
    tag_velocity_m_s: float = 0.02  # the last metre to bottom
    tag_clearance_m: float = 0.3  # the approach stops this far above the lift-off point
    tag_wob_n: float = 5000.0  # bottom found: surface WOB (short average) above this
    skip_tare: bool = False  # start drilling at once, tare = the first hook load (on bottom!)
    drilloff_start_s: float | None = None  # sim time at which the block is locked
    drilloff_duration_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("pickup_velocity_m_s", "tag_velocity_m_s", "tag_wob_n"):
            _positive(name, getattr(self, name))
        for name in ("pickup_clearance_m", "settle_s", "tare_s", "tag_clearance_m"):
            _non_negative(name, getattr(self, name))
        if not 0.0 < self.offbottom_slope_fraction < 1.0:
            raise ValueError(
                f"offbottom_slope_fraction must be in (0, 1), got {self.offbottom_slope_fraction!r}"
            )
        if self.drilloff_start_s is not None:
            _non_negative("drilloff_start_s", self.drilloff_start_s)
            _positive("drilloff_duration_s", self.drilloff_duration_s)


@dataclass(frozen=True)
class Setpoints:
    """The driller's set-points: a WOB schedule and the ROP and torque ceilings.

    ``wob_schedule``: ``((t_s, wob_n), ...)`` in increasing time, the first applies from the
    start (whatever its time); ``rop_max_m_s`` / ``torque_max_nm``: None switches the mode off.
    """

    wob_schedule: tuple[tuple[float, float], ...]
    rop_max_m_s: float | None = None
    torque_max_nm: float | None = None

    def __post_init__(self) -> None:
        if not self.wob_schedule:
            raise ValueError("wob_schedule needs at least one (t_s, wob_n) entry")
        last = -math.inf
        for t_s, wob in self.wob_schedule:
            if not (math.isfinite(t_s) and t_s > last):
                raise ValueError(f"wob_schedule times must increase, got {self.wob_schedule!r}")
            _positive("wob set-point", wob)
            last = t_s
        if self.rop_max_m_s is not None:
            _positive("rop_max_m_s", self.rop_max_m_s)
        if self.torque_max_nm is not None:
            _positive("torque_max_nm", self.torque_max_nm)

    def wob_at(self, t_s: float) -> float:
        """The WOB set-point in force at ``t_s``."""
        value = self.wob_schedule[0][1]
        for start, wob in self.wob_schedule[1:]:
            if t_s >= start:
                value = wob
            else:
                break
        return value


@dataclass
class _Mode:
    """One PI of the selector: ``f_i = ff + k_p (b r - y) + I``."""

    kp: float
    ki: float
    t_track_s: float
    integral: float = 0.0
    output: float = 0.0

    def propose(self, r: float, y: float, b: float, ff: float = 0.0) -> float:
        self.output = ff + self.kp * (b * r - y) + self.integral
        return self.output

    def track(self, r: float, y: float, applied: float, dt_s: float) -> None:
        self.integral += dt_s * (self.ki * (r - y) + (applied - self.output) / self.t_track_s)

    def align(self, r: float, y: float, b: float, applied: float, ff: float = 0.0) -> None:
        """Bumpless start: the integral that makes this mode's output the applied feed."""
        self.integral = applied - ff - self.kp * (b * r - y)
        self.output = applied


@dataclass
class _Trace:
    """What the law did in the last sample (for logs, replays and tests)."""

    phase: str = "pickup"
    mode: str = ""
    feed_m_s: float = 0.0
    surface_wob_n: float = math.nan
    wob_setpoint_n: float = math.nan
    outputs: dict[str, float] = field(default_factory=dict)


class AutoDriller(SampledController):
    """WOB / ROP / torque auto-driller with its tare procedure (see the module docstring)."""

    MEASUREMENTS = (
        "hook_load_n",
        "block_position_m",
        "block_velocity_m_s",
        "surface_torque_nm",
        "top_drive_speed_rad_s",
    )
    COMMANDS = ("block_velocity_cmd_m_s",)
    #: a gap in the samples holds the state (no restart of the procedure)
    max_interval_s = math.inf

    def __init__(
        self, gains: AutoDrillerGains, setpoints: Setpoints, procedure: Procedure | None = None
    ) -> None:
        super().__init__()
        self.gains = gains
        self.setpoints = setpoints
        self.procedure = procedure or Procedure()
        for name in ("pickup_velocity_m_s", "tag_velocity_m_s"):
            if getattr(self.procedure, name) > gains.speed_limit_m_s:
                raise ValueError(
                    f"{name} {getattr(self.procedure, name)!r} m/s exceeds the drawworks' speed "
                    f"limit {gains.speed_limit_m_s!r} m/s"
                )
        self.trace = _Trace()
        self._reset_law()

    def set_setpoints(self, setpoints: Setpoints) -> None:
        """New set-points (the driller's); while drilling the modes restart without a bump."""
        self.setpoints = setpoints
        if self.phase in DRILLING and self._initialised:
            self._align_modes(
                self.trace.feed_m_s,
                setpoints.wob_at(self.t_last_s or 0.0),
                self.trace.surface_wob_n,
                self._avg["feed"].value or 0.0,
                self._avg["torque"].value or 0.0,
            )

    @classmethod
    def from_config(
        cls,
        config: Mapping[str, Any],
        setpoints: Setpoints | None = None,
        procedure: Procedure | None = None,
        **tuning: float,
    ) -> AutoDriller:
        """Tuned from a resolved configuration mapping (``sim/config``): the string, the
        compensator, the sea state's heave period, the bit's radius and the drawworks. The
        WOB set-point defaults to the configuration's ``bit_rock.wob_static_n``."""
        try:
            bit_radius = float(config["bit_rock"]["bit_radius_m"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"configuration has no bit_rock.bit_radius_m ({exc})") from exc
        drawworks = drawworks_properties(config)
        if not drawworks.enabled:
            raise ValueError("the configuration's drawworks is disabled: nothing to command")
        gains = AutoDrillerGains.tuned(
            axial_properties(config),
            drawworks,
            torsional_properties(config),
            heave_period_s(config),
            bit_radius,
            **tuning,
        )
        if setpoints is None:
            setpoints = Setpoints(((0.0, float(config["bit_rock"]["wob_static_n"])),))
        return cls(gains, setpoints, procedure)

    # state ------------------------------------------------------------------------------------

    def _reset_law(self) -> None:
        g, p = self.gains, self.procedure
        self._avg = {
            name: MovingAverage(g.averaging_window_s) for name in ("hook", "torque", "feed")
        }
        self._hook_fast = MovingAverage(g.tag_window_s)
        self._rate = RateLimiter(g.acceleration_max_m_s2)
        self._modes = {
            "wob": _Mode(g.wob_kp, g.wob_ki, _track_time(g.wob_kp, g.wob_ki)),
            "rop": _Mode(g.rop_kp, g.rop_ki, _track_time(g.rop_kp, g.rop_ki)),
            "torque": _Mode(g.torque_kp, g.torque_ki, _track_time(g.torque_kp, g.torque_ki)),
        }
        self._history: deque[tuple[float, float, float]] = deque()  # (t, hook avg, block)
        self.phase = "drill" if p.skip_tare else "pickup"
        self.mode = ""
        self.fault_reason = ""
        self.tare_hook_load_n: float | None = None
        self.tare_torque_nm: float | None = None
        self.liftoff_block_m: float | None = None
        self.tag_block_m: float | None = None
        self.drilloff_started_s: float | None = None
        self.drilloff_done = False
        self.events: list[tuple[float, str]] = []  # (t_s, text): phase changes and why
        self._phase_t0 = 0.0
        self._target_block_m: float | None = None
        self._tare_sum = [0.0, 0.0, 0.0]  # hook*dt, torque*dt, dt
        self._initialised = False
        self._steady_velocity = 0.0
        self._steady_since = 0.0
        self.trace = _Trace(phase=self.phase)

    def _initial_command(self) -> dict[str, float]:
        return {"block_velocity_cmd_m_s": 0.0}

    @property
    def _off_bottom_window(self) -> float:
        """Off bottom the hook load rings at the hanging string's period (and heaves): the
        settle waits one of the longer of that and the averaging window."""
        return max(self.gains.averaging_window_s, self.gains.tag_window_s)

    @property
    def _tare_time(self) -> float:
        return self.procedure.tare_s or 2.0 * self._off_bottom_window

    def _enter(self, t_s: float, phase: str, why: str) -> None:
        self.phase = phase
        self._phase_t0 = t_s
        self.events.append((t_s, f"{phase}: {why}"))

    # the law ----------------------------------------------------------------------------------

    def _law(self, dt_s: float | None, m: dict[str, float]) -> dict[str, float]:
        g = self.gains
        t = float(self.t_last_s if self.t_last_s is not None else 0.0)
        if dt_s is None:
            if not self._initialised:
                self._start(t, m)
            dt_s = 0.0
        hook = self._avg["hook"].update(m["hook_load_n"], dt_s)
        hook_fast = self._hook_fast.update(m["hook_load_n"], dt_s)
        torque = self._avg["torque"].update(m["surface_torque_nm"], dt_s)
        feed_rate = self._avg["feed"].update(-m["block_velocity_m_s"], dt_s)
        block = m["block_position_m"]
        self._history.append((t, hook, block))
        while self._history and t - self._history[0][0] > g.averaging_window_s:
            self._history.popleft()
        wob_set = self.setpoints.wob_at(t)
        surface_wob = math.nan if self.tare_hook_load_n is None else self.tare_hook_load_n - hook
        surface_wob_fast = (
            math.nan if self.tare_hook_load_n is None else self.tare_hook_load_n - hook_fast
        )

        # The string's inertia shows in the hook load while the block accelerates (134 t at
        # 0.05 m/s^2 is 6.7 kN), and the hanging string rings after it: bottom is looked for
        # only once the block has moved steadily for a whole tag window.
        if abs(m["block_velocity_m_s"] - self._steady_velocity) > 1e-3:
            self._steady_velocity = m["block_velocity_m_s"]
            self._steady_since = t
        if t - self._steady_since < g.tag_window_s:
            surface_wob_fast = math.nan
        target = self._procedure_target(t, dt_s, m, hook, torque, surface_wob_fast)
        in_charge = self.phase in DRILLING
        if in_charge:
            target = self._select(wob_set, surface_wob, feed_rate, torque)
        feed = self._limit(target, block, dt_s)
        if in_charge:
            for name, mode in self._modes.items():
                r, y = self._mode_signal(name, wob_set, surface_wob, feed_rate, torque)
                if r is not None:
                    mode.track(r, y, feed, dt_s)
        else:
            self.mode = ""
        self.trace = _Trace(
            phase=self.phase,
            mode=self.mode,
            feed_m_s=feed,
            surface_wob_n=surface_wob,
            wob_setpoint_n=wob_set,
            outputs={k: v.output for k, v in self._modes.items()},
        )
        return {"block_velocity_cmd_m_s": float(-feed)}

    def _start(self, t: float, m: dict[str, float]) -> None:
        self._initialised = True
        for avg in self._avg.values():
            avg.reset()
        self._hook_fast.reset()
        self._rate.reset(
            clamp(-m["block_velocity_m_s"], -self.gains.speed_limit_m_s, self.gains.speed_limit_m_s)
        )
        self._phase_t0 = t
        if self.procedure.skip_tare:
            self.tare_hook_load_n = m["hook_load_n"]
            self.tare_torque_nm = m["surface_torque_nm"]
            self._enter(t, "drill", "tare skipped: the first hook load is the tare")
            self._align_modes(0.0, self.setpoints.wob_at(t), 0.0, 0.0, m["surface_torque_nm"])
        else:
            self._enter(t, "pickup", "hoisting off bottom to tare")

    def _mode_signal(
        self, name: str, wob_set: float, wob: float, feed_rate: float, torque: float
    ) -> tuple[float | None, float]:
        """(set-point, measurement) of a mode; set-point None: the mode is off."""
        if name == "wob":
            return wob_set, wob
        if name == "rop":
            return self.setpoints.rop_max_m_s, feed_rate
        return self.setpoints.torque_max_nm, torque

    def _feedforward(self, name: str) -> float:
        if name == "rop" and self.setpoints.rop_max_m_s is not None:
            return self.setpoints.rop_max_m_s
        return 0.0

    def _select(self, wob_set: float, wob: float, feed_rate: float, torque: float) -> float:
        b = self.gains.setpoint_weight
        best, best_name = math.inf, ""
        for name, mode in self._modes.items():
            r, y = self._mode_signal(name, wob_set, wob, feed_rate, torque)
            if r is None:
                mode.output = math.inf
                continue
            weight = 1.0 if name == "rop" else b
            value = mode.propose(r, y, weight, self._feedforward(name))
            if value < best:
                best, best_name = value, name
        self.mode = best_name
        return best

    def _align_modes(
        self, applied: float, wob_set: float, wob: float, feed_rate: float, torque: float
    ) -> None:
        b = self.gains.setpoint_weight
        for name, mode in self._modes.items():
            r, y = self._mode_signal(name, wob_set, wob, feed_rate, torque)
            if r is not None:
                weight = 1.0 if name == "rop" else b
                mode.align(r, y, weight, applied, self._feedforward(name))

    def _limit(self, target: float, block: float, dt_s: float) -> float:
        """Ceiling, hoist limit, travel envelope, then the acceleration limit."""
        g = self.gains
        if self.phase in DRILLING:
            feed = clamp(target, -g.hoist_velocity_max_m_s, g.feed_velocity_max_m_s)
        else:
            feed = clamp(target, -g.speed_limit_m_s, g.speed_limit_m_s)
        low = g.travel_range_m[0] + g.end_margin_m
        high = g.travel_range_m[1] - g.end_margin_m
        # brake in time for the ends of the travel (half the acceleration: room for the
        # limiter's discrete steps)
        brake = 0.5 * g.acceleration_max_m_s2
        down_room = max(0.0, block - low)
        up_room = max(0.0, high - block)
        feed = min(feed, math.sqrt(2.0 * brake * down_room))
        feed = max(feed, -math.sqrt(2.0 * brake * up_room))
        if dt_s > 0.0:
            feed = self._rate.update(feed, dt_s)
        else:
            feed = self._rate.value if self._rate.value is not None else 0.0
        if self.phase in DRILLING and down_room <= 0.01:
            self._enter(self.t_last_s or 0.0, "stand_drilled", f"block at {block:.3f} m")
        return clamp(feed, -g.speed_limit_m_s, g.speed_limit_m_s)

    # the procedure ----------------------------------------------------------------------------

    def _procedure_target(
        self,
        t: float,
        dt_s: float,
        m: dict[str, float],
        hook: float,
        torque: float,
        wob_fast: float,
    ) -> float:
        """The feed the procedure asks for (drilling: 0, the PIs decide)."""
        g, p = self.gains, self.procedure
        block = m["block_position_m"]
        high = g.travel_range_m[1] - g.end_margin_m
        if self.phase == "pickup":
            if block >= high - 0.01:
                self.fault_reason = (
                    f"no room to pick up off bottom: block at {block:.3f} m, travel ends at "
                    f"{g.travel_range_m[1]:g} m"
                )
                self._enter(t, "fault", self.fault_reason)
                return 0.0
            if self._off_bottom(t, block):
                self.liftoff_block_m = block - 1.5 * p.pickup_velocity_m_s * g.averaging_window_s
                self._target_block_m = min(block + p.pickup_clearance_m, high)
                self._enter(t, "settle", f"off bottom at block {block:.3f} m; clearance")
            return -p.pickup_velocity_m_s
        if self.phase == "settle":
            target = self._target_block_m if self._target_block_m is not None else block
            if block < target - 1e-3:
                return -min(
                    p.pickup_velocity_m_s,
                    math.sqrt(2.0 * 0.5 * g.acceleration_max_m_s2 * (target - block)),
                )
            settle = p.settle_s or self._off_bottom_window
            if self._target_block_m is not None:
                self._target_block_m = None
                self._phase_t0 = t
            if t - self._phase_t0 >= settle:
                self._tare_sum = [0.0, 0.0, 0.0]
                self._enter(t, "tare", f"averaging over {self._tare_time:g} s")
            return 0.0
        if self.phase == "tare":
            self._tare_sum[0] += m["hook_load_n"] * dt_s
            self._tare_sum[1] += m["surface_torque_nm"] * dt_s
            self._tare_sum[2] += dt_s
            if self._tare_sum[2] >= self._tare_time:
                self.tare_hook_load_n = self._tare_sum[0] / self._tare_sum[2]
                self.tare_torque_nm = self._tare_sum[1] / self._tare_sum[2]
                self._enter(
                    t,
                    "approach",
                    f"tare hook load {self.tare_hook_load_n:.6g} N, off-bottom torque "
                    f"{self.tare_torque_nm:.6g} N m",
                )
            return 0.0
        if self.phase == "approach":
            liftoff = block if self.liftoff_block_m is None else self.liftoff_block_m
            stop_at = liftoff + p.tag_clearance_m
            if block <= stop_at or wob_fast >= p.tag_wob_n:
                self._enter(t, "tag", f"block {block:.3f} m: slow to tag bottom")
                return p.tag_velocity_m_s
            room = block - stop_at
            return min(
                p.pickup_velocity_m_s,
                max(p.tag_velocity_m_s, math.sqrt(2.0 * 0.5 * g.acceleration_max_m_s2 * room)),
            )
        if self.phase == "tag":
            if wob_fast >= p.tag_wob_n:
                self.tag_block_m = block
                self._enter(t, "drill", f"on bottom at block {block:.3f} m (WOB {wob_fast:.4g} N)")
                applied = self._rate.value or 0.0
                wob = (self.tare_hook_load_n or hook) - hook
                self._align_modes(
                    applied, self.setpoints.wob_at(t), wob, self._avg["feed"].value or 0.0, torque
                )
                return applied
            return p.tag_velocity_m_s
        if self.phase == "drill":
            if (
                p.drilloff_start_s is not None
                and not self.drilloff_done
                and t >= p.drilloff_start_s
            ):
                self.drilloff_started_s = t
                self._enter(t, "drilloff", f"block locked for {p.drilloff_duration_s:g} s")
                return 0.0
            return 0.0
        if self.phase == "drilloff":
            assert self.drilloff_started_s is not None
            if t - self.drilloff_started_s >= p.drilloff_duration_s:
                self.drilloff_done = True
                self._enter(t, "drill", "drill-off test done")
                applied = self._rate.value or 0.0
                wob = (self.tare_hook_load_n or hook) - hook
                self._align_modes(
                    applied, self.setpoints.wob_at(t), wob, self._avg["feed"].value or 0.0, torque
                )
                return applied
            return 0.0
        return 0.0  # stand_drilled, fault: hold the block

    def _off_bottom(self, t: float, block: float) -> bool:
        """The averaged hook load has stopped rising over a whole window of hoisting."""
        g, p = self.gains, self.procedure
        if t - self._phase_t0 < 2.0 * g.averaging_window_s or not self._avg["hook"].filled:
            return False
        t0, hook0, block0 = self._history[0]
        _, hook1, block1 = self._history[-1]
        if t - t0 < 0.9 * g.averaging_window_s or block1 - block0 <= 0.0:
            return False
        slope = (hook1 - hook0) / (block1 - block0)  # N per metre of block rise
        return slope < p.offbottom_slope_fraction * g.hoisting_stiffness_n_m


def _track_time(kp: float, ki: float) -> float:
    """Back-calculation tracking time: the integral time ``k_p / k_i`` (1 s without one)."""
    return kp / ki if kp > 0.0 and ki > 0.0 else 1.0


def schedule_from_lists(
    times_s: Sequence[float], values_n: Sequence[float], default_n: float
) -> tuple[tuple[float, float], ...]:
    """A WOB schedule from two parallel lists (ROS parameters); empty: ``default_n`` from 0."""
    if len(times_s) != len(values_n):
        raise ValueError(
            f"wob schedule: {len(times_s)} times but {len(values_n)} values; they pair up"
        )
    if not times_s:
        return ((0.0, float(default_n)),)
    return tuple((float(t), float(v)) for t, v in zip(times_s, values_n, strict=True))


# The auto-driller's parameters (what autodriller_node declares and a scenario may set):
# name -> (default, low, high, description). Set-points first (a driller's knobs, writable while
# the node runs), then the tuning, the tare procedure and the drill-off test.
PARAMETERS: dict[str, tuple[float, float, float, str]] = {
    # set-points (writable)
    "wob_setpoint_n": (
        -1.0,
        -1.0,
        1.0e7,
        "WOB set-point (N); < 0: the config's bit_rock.wob_static_n (ignored with a schedule)",
    ),
    "rop_max_m_s": (0.0, 0.0, 1.0, "ROP mode ceiling (m/s, block feed rate); 0: off"),
    "torque_max_nm": (0.0, 0.0, 1.0e6, "torque mode ceiling (surface, N m); 0: off"),
    # tuning
    "bandwidth_periods": (
        10.0,
        2.0,
        1000.0,
        "WOB loop natural period in averaging windows (w_n = 2 pi / (n T_avg))",
    ),
    "damping_ratio": (1.0, 0.3, 5.0, "WOB loop damping ratio zeta"),
    "setpoint_weight": (0.5, 0.0, 1.0, "set-point weight b of the proportional terms"),
    "compensator_stiffness_factor": (
        1.0,
        0.1,
        100.0,
        "compensator stiffness the loop sees over the gas spring k_T (AHC on: 1 + its "
        "position_stiffness_factor)",
    ),
    "feed_velocity_max_m_s": (0.1, 1e-4, 10.0, "feed-velocity ceiling (m/s, down)"),
    "hoist_velocity_max_m_s": (
        0.1,
        0.0,
        10.0,
        "the most a mode may hoist while drilling (m/s, up)",
    ),
    "acceleration_max_m_s2": (0.05, 1e-4, 10.0, "block velocity command rate limit"),
    "end_margin_m": (0.25, 0.0, 10.0, "the block stops this far inside its travel range"),
    # tare procedure and drill-off test
    "pickup_velocity_m_s": (0.1, 1e-3, 10.0, "hoisting off bottom (and approach) speed"),
    "pickup_clearance_m": (0.5, 0.0, 10.0, "further hoist once off bottom (m)"),
    "offbottom_slope_fraction": (
        0.1,
        0.01,
        0.9,
        "off bottom: hook-load rise per metre below this fraction of k_h",
    ),
    "settle_s": (
        0.0,
        0.0,
        3600.0,
        "hold before the tare (s); 0: one window (the longer of the averaging window and the "
        "hanging string's axial period)",
    ),
    "tare_s": (0.0, 0.0, 3600.0, "tare averaging time (s); 0: two such windows"),
    "tag_velocity_m_s": (0.02, 1e-4, 1.0, "set-down speed for the last of the way (m/s)"),
    "tag_clearance_m": (0.3, 0.0, 30.0, "slow down this far above the lift-off point (m)"),
    "tag_wob_n": (5000.0, 1.0, 1.0e6, "bottom found: surface WOB above this (N)"),
    "drilloff_start_s": (
        -1.0,
        -1.0,
        1.0e7,
        "drill-off test: lock the block at (sim s); < 0 off",
    ),
    "drilloff_duration_s": (0.0, 0.0, 1.0e6, "drill-off test: how long the block is locked"),
}
ARRAY_PARAMETERS: dict[str, str] = {
    "wob_schedule_t_s": "WOB schedule: sim times (s) of the set-points; empty: none",
    "wob_schedule_n": "WOB schedule: the set-points (N), paired with wob_schedule_t_s",
}
BOOL_PARAMETERS: dict[str, tuple[bool, str]] = {
    "skip_tare": (False, "start drilling at once with the first hook load as the tare"),
}
WRITABLE_PARAMETERS = frozenset({"wob_setpoint_n", "rop_max_m_s", "torque_max_nm"})
_TUNING = (
    "bandwidth_periods",
    "damping_ratio",
    "setpoint_weight",
    "compensator_stiffness_factor",
    "feed_velocity_max_m_s",
    "hoist_velocity_max_m_s",
    "acceleration_max_m_s2",
    "end_margin_m",
)


def parameter_values(given: Mapping[str, Any]) -> dict[str, Any]:
    """Every parameter's value: ``given`` over the defaults, each checked against its range
    and type. Raises ``ValueError`` naming an unknown parameter or a bad value."""
    known = {*PARAMETERS, *ARRAY_PARAMETERS, *BOOL_PARAMETERS}
    unknown = sorted(set(given) - known)
    if unknown:
        raise ValueError(
            f"unknown auto-driller parameter(s) {', '.join(unknown)}; known: "
            f"{', '.join(sorted(known))}"
        )
    values: dict[str, Any] = {}
    for name, (default, low, high, _) in PARAMETERS.items():
        value = given.get(name, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{name} = {value!r} is not a number")
        if not (math.isfinite(value) and low <= value <= high):
            raise ValueError(f"{name} = {value!r} is out of range; allowed [{low:g}, {high:g}]")
        values[name] = float(value)
    for name in ARRAY_PARAMETERS:
        value = given.get(name, [])
        if not isinstance(value, (list, tuple)) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
        ):
            raise ValueError(f"{name} = {value!r} is not a list of numbers")
        values[name] = [float(v) for v in value]
    for name, (default, _) in BOOL_PARAMETERS.items():
        value = given.get(name, default)
        if not isinstance(value, bool):
            raise ValueError(f"{name} = {value!r} is not true or false")
        values[name] = value
    return values


def setpoints_from_parameters(config: Mapping[str, Any], values: Mapping[str, Any]) -> Setpoints:
    """The set-points of a parameter set (:func:`parameter_values`)."""
    default = float(values["wob_setpoint_n"])
    if default < 0.0:
        default = float(config["bit_rock"]["wob_static_n"])
    schedule = schedule_from_lists(values["wob_schedule_t_s"], values["wob_schedule_n"], default)
    return Setpoints(
        schedule,
        rop_max_m_s=values["rop_max_m_s"] or None,
        torque_max_nm=values["torque_max_nm"] or None,
    )


def from_parameters(config: Mapping[str, Any], given: Mapping[str, Any]) -> AutoDriller:
    """The auto-driller a parameter set gives, tuned from ``config`` (``sim/config``): what
    autodriller_node builds, and what a replay of its bag rebuilds."""
    v = parameter_values(given)
    procedure = Procedure(
        pickup_velocity_m_s=v["pickup_velocity_m_s"],
        pickup_clearance_m=v["pickup_clearance_m"],
        offbottom_slope_fraction=v["offbottom_slope_fraction"],
        settle_s=v["settle_s"],
        tare_s=v["tare_s"],
        tag_velocity_m_s=v["tag_velocity_m_s"],
        tag_clearance_m=v["tag_clearance_m"],
        tag_wob_n=v["tag_wob_n"],
        skip_tare=v["skip_tare"],
        drilloff_start_s=None if v["drilloff_start_s"] < 0.0 else v["drilloff_start_s"],
        drilloff_duration_s=v["drilloff_duration_s"],
    )
    return AutoDriller.from_config(
        config,
        setpoints_from_parameters(config, v),
        procedure,
        **{name: v[name] for name in _TUNING},
    )
