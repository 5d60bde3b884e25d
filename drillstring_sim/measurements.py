"""What a rig measures: one output period of the model turned into the controllers' measurements.

The controllers (control/) see only what a rig measures at the surface and what its motion
reference unit (MRU) reports, never the model's internals (docs/controllers.md). This module is
the one place that turns a period's :class:`~drillstring_sim.model.StepOutputs` into those
measurements, so that every closed loop hands the controllers the same numbers bit for bit:

- the ROS loop: ``sim_node`` publishes them (``joint_states`` through topics.py, which takes the
  surface entries from :func:`surface`; ``platform/motion`` through node/motion.py, which is an
  :class:`Mru`), and the controller nodes (node/controllers.py) read them back into the dict
  under :data:`JOINT_FIELDS` / :data:`MOTION_FIELDS` (float64 end to end, so nothing rounds);
- an in-process loop: :meth:`RigMeasurements.measure` gives the same dict directly.

The measurement dict (``RigMeasurements.measure(out) -> dict[str, float]``, keys
:data:`MEASUREMENT_KEYS`; SI units, the signs of docs/controllers.md):

====================================  =========================================================
``top_drive_speed_rad_s``              top-drive speed (the plant's actual top speed)
``surface_torque_nm``                  surface torque, + driving the string forward
``stroke_m``                           compensator stroke, z-down extension
``hook_load_n``                        hook load (the compensator's force on the string)
``block_position_m``                   travelling block height in its range (0 = lowest)
``block_velocity_m_s``                 travelling block velocity, up positive
``heave_m``                            MRU heave, up positive (sensor model below)
``heave_velocity_m_s``                 MRU heave rate, up positive
``drift_x_m``, ``drift_y_m``           MRU horizontal offset (REP-103 x, y)
``drift_velocity_x_m_s``, ``..._y..``  their rates
====================================  =========================================================

The surface signals are exact (a top-drive encoder, a torque sub and a hook-load cell are far
more accurate than anything the controllers here are sensitive to). The MRU has a sensor model
(:class:`MruSpec`, config section ``sensors``; all zero by default: the ideal MRU, which reports
exactly the applied platform motion, ``sim/applied_inputs``):

- **delay** ``mru_delay_s``: the sample of time ``t`` reports the motion at ``t - delay``
  (linear interpolation between the output periods; before the first period the first sample
  is held): the MRU's filter and transmission latency;
- **bias drift** ``mru_bias_m_per_h``: a heave offset growing linearly with the model time from
  the start, ``b = rate * t / 3600`` (the drift of a double-integrated accelerometer that the
  MRU's high-pass has not removed);
- **noise** ``mru_noise_m``: white Gaussian noise of that standard deviation on the heave, one
  draw per output period. The draw is a function of ``mru_seed`` and the period index
  ``round(t / period)`` alone (a SplitMix64 hash and Box-Muller, pure Python, so it does not
  depend on numpy's generator versions): two runs, a restore or resim give the same noise.

The heave rate is the backward difference over the output period of the delayed, biased heave
*without* the white noise: an MRU's velocity comes from its integrated accelerations, not from
differencing its own position output (differencing 1 cm of white noise at 100 Hz would give
1.4 m/s of rate noise, more than the 0.84 m/s rate of a 1.5 m, 11.2 s heave). The first period
after a start or a reset has no previous sample and reports a zero rate (``Mru.save_state``
and ``restore_state`` go with a snapshot and restore of the model). The
horizontal offset is delayed like the heave but carries no noise or bias (it is the dynamic
positioning system's reference, which no controller here uses). The parameters are recorded in
every bag with the resolved configuration (``/sim/config``).

What the room may import: the model's types (for annotations) and nothing else of ours.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from drillstring_sim.model.types import StepOutputs

__all__ = [
    "JOINT_FIELDS",
    "MEASUREMENT_KEYS",
    "MOTION_FIELDS",
    "MRU_KEYS",
    "SURFACE_KEYS",
    "Mru",
    "MruSpec",
    "RigMeasurements",
    "surface",
]

SURFACE_KEYS: tuple[str, ...] = (
    "top_drive_speed_rad_s",
    "surface_torque_nm",
    "stroke_m",
    "hook_load_n",
    "block_position_m",
    "block_velocity_m_s",
)
MRU_KEYS: tuple[str, ...] = (
    "drift_x_m",
    "drift_y_m",
    "heave_m",
    "drift_velocity_x_m_s",
    "drift_velocity_y_m_s",
    "heave_velocity_m_s",
)
MEASUREMENT_KEYS: tuple[str, ...] = SURFACE_KEYS + MRU_KEYS

# StepOutputs attribute of each surface signal
_SURFACE_ATTRS: tuple[tuple[str, str], ...] = (
    ("top_drive_speed_rad_s", "rotary_speed_rad_s"),
    ("surface_torque_nm", "top_torque_nm"),
    ("stroke_m", "stroke_m"),
    ("hook_load_n", "top_tension_n"),
    ("block_position_m", "block_position_m"),
    ("block_velocity_m_s", "block_velocity_m_s"),
)
#: where each surface signal travels on ROS: ``joint_states`` (joint name, JointState field)
JOINT_FIELDS: dict[str, tuple[str, str]] = {
    "top_drive_speed_rad_s": ("top_drive", "velocity"),
    "surface_torque_nm": ("top_drive", "effort"),
    "stroke_m": ("compensator", "position"),
    "hook_load_n": ("compensator", "effort"),
    "block_position_m": ("block", "position"),
    "block_velocity_m_s": ("block", "velocity"),
}
#: where each MRU value travels on ROS: ``platform/motion`` (nav_msgs/Odometry attribute path)
MOTION_FIELDS: dict[str, tuple[str, ...]] = {
    "drift_x_m": ("pose", "pose", "position", "x"),
    "drift_y_m": ("pose", "pose", "position", "y"),
    "heave_m": ("pose", "pose", "position", "z"),
    "drift_velocity_x_m_s": ("twist", "twist", "linear", "x"),
    "drift_velocity_y_m_s": ("twist", "twist", "linear", "y"),
    "heave_velocity_m_s": ("twist", "twist", "linear", "z"),
}


def surface(out: StepOutputs) -> dict[str, float]:
    """The surface signals of one period (exact; keys :data:`SURFACE_KEYS`)."""
    return {key: float(getattr(out, attr)) for key, attr in _SURFACE_ATTRS}


@dataclass(frozen=True)
class MruSpec:
    """The MRU's sensor model (module docstring); config section ``sensors``, all 0: ideal."""

    noise_m: float = 0.0  # sensors.mru_noise_m: standard deviation of the heave noise
    delay_s: float = 0.0  # sensors.mru_delay_s
    bias_m_per_h: float = 0.0  # sensors.mru_bias_m_per_h: heave bias growth rate
    seed: int = 0  # sensors.mru_seed

    def __post_init__(self) -> None:
        for name in ("noise_m", "delay_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ValueError(f"MRU {name} must be a finite number >= 0, got {value!r}")
        if not (isinstance(self.bias_m_per_h, (int, float)) and math.isfinite(self.bias_m_per_h)):
            raise ValueError(f"MRU bias_m_per_h must be finite, got {self.bias_m_per_h!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"MRU seed must be an integer >= 0, got {self.seed!r}")

    @property
    def ideal(self) -> bool:
        """No noise, delay or bias: the MRU reports the applied motion exactly."""
        return self.noise_m == 0.0 and self.delay_s == 0.0 and self.bias_m_per_h == 0.0

    @classmethod
    def from_config(cls, cfg: Any) -> MruSpec:
        """From a SimConfig (its ``sensors`` section)."""
        s = cfg.sensors
        return cls(s.mru_noise_m, s.mru_delay_s, s.mru_bias_m_per_h, int(s.mru_seed))

    @classmethod
    def from_mapping(cls, config: Mapping[str, Any]) -> MruSpec:
        """From a resolved configuration mapping (``/sim/config``'s ``config``; a mapping
        without a ``sensors`` section, e.g. an older bag's, is the ideal MRU)."""
        s = config.get("sensors") or {}
        return cls(
            float(s.get("mru_noise_m", 0.0)),
            float(s.get("mru_delay_s", 0.0)),
            float(s.get("mru_bias_m_per_h", 0.0)),
            int(s.get("mru_seed", 0)),
        )


_MASK64 = (1 << 64) - 1


def _splitmix64(x: int) -> int:
    """SplitMix64's output function (Steele, Lea & Flood 2014): a 64-bit mixing hash."""
    z = (x + 0x9E3779B97F4A7C15) & _MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
    return z ^ (z >> 31)


def standard_normal(seed: int, k: int) -> float:
    """A standard normal draw that depends only on ``(seed, k)`` (Box-Muller on two
    SplitMix64 uniforms; ``k`` >= 0)."""
    base = _splitmix64((seed & _MASK64) ^ 0x5DEECE66D) ^ ((2 * k) & _MASK64)
    u1 = ((_splitmix64(base) >> 11) + 1) * 2.0**-53  # (0, 1]
    u2 = (_splitmix64(base ^ 1) >> 11) * 2.0**-53  # [0, 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


class Mru:
    """The motion reference unit of one session: ``sample(out)`` once per output period.

    Stateful (the delay line and the previous sample of the rate): :meth:`save_state` and
    :meth:`restore_state` go with the model's snapshot and restore (sim_node does so), so that
    a restored session repeats its MRU samples bit for bit. A sample whose model time does not
    increase without such a restore (a reset) drops the delay line's samples from that time
    on and reports a zero rate, as after a start.
    """

    def __init__(self, period_s: float, spec: MruSpec | None = None) -> None:
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise ValueError(f"period_s must be > 0, got {period_s!r}")
        self.period_s = float(period_s)
        self.spec = MruSpec() if spec is None else spec
        self._line: deque[tuple[float, float, float, float]] = deque()  # t, x, y, heave
        self._last: tuple[float, float, float, float] | None = None  # t, x, y, heave (no noise)

    def reset(self) -> None:
        """Forget the history: the next sample is treated as the first."""
        self._line.clear()
        self._last = None

    def save_state(self) -> tuple[tuple[tuple[float, float, float, float], ...], Any]:
        """The delay line and the previous sample (picklable)."""
        return tuple(self._line), self._last

    def restore_state(self, state: tuple[Any, Any] | None) -> None:
        """Back to a :meth:`save_state` (None: as at the start)."""
        if state is None:
            self.reset()
            return
        line, last = state
        self._line = deque(line)
        self._last = last

    def _delayed(self, t_s: float) -> tuple[float, float, float]:
        """The buffered motion at ``t_s`` (linear interpolation; the oldest sample before it)."""
        line = self._line
        while len(line) >= 2 and line[1][0] <= t_s:
            line.popleft()
        t0, x0, y0, z0 = line[0]
        if t_s <= t0 or len(line) == 1:
            return x0, y0, z0
        t1, x1, y1, z1 = line[1]
        w = (t_s - t0) / (t1 - t0)
        return x0 + w * (x1 - x0), y0 + w * (y1 - y0), z0 + w * (z1 - z0)

    def sample(self, out: StepOutputs) -> tuple[float, float, float, float, float, float]:
        """(drift x, drift y, heave, their rates) of one period, in the order of
        :data:`MRU_KEYS`; advances the delay line."""
        spec = self.spec
        t = float(out.t_s)
        now = (t, float(out.drift_x_m), float(out.drift_y_m), float(out.heave_m))
        last = self._last
        if last is not None and not t > last[0]:  # a reset or a restore: time went back
            while self._line and self._line[-1][0] >= t:
                self._line.pop()
            last = None
        if spec.delay_s > 0.0:
            self._line.append(now)
            x, y, z = self._delayed(t - spec.delay_s)
        else:
            x, y, z = now[1], now[2], now[3]
        if spec.bias_m_per_h != 0.0:
            z += spec.bias_m_per_h * t / 3600.0
        rates = (0.0, 0.0, 0.0)
        if last is not None:
            dt = t - last[0]
            rates = ((x - last[1]) / dt, (y - last[2]) / dt, (z - last[3]) / dt)
        self._last = (t, x, y, z)
        if spec.noise_m > 0.0:
            z += spec.noise_m * standard_normal(spec.seed, max(0, round(t / self.period_s)))
        return x, y, z, rates[0], rates[1], rates[2]

    def measure(self, out: StepOutputs) -> dict[str, float]:
        """:meth:`sample` as a dict keyed by :data:`MRU_KEYS`."""
        return dict(zip(MRU_KEYS, self.sample(out), strict=True))


class RigMeasurements:
    """The measurement dict of every period: :func:`surface` and the :class:`Mru`.

    ``measure(out)`` once per output period, in order (the MRU is stateful)."""

    def __init__(self, period_s: float, mru: MruSpec | None = None) -> None:
        self.mru = Mru(period_s, mru)

    @classmethod
    def from_config(cls, cfg: Any) -> RigMeasurements:
        """For a SimConfig: its output period and its ``sensors`` section."""
        return cls(cfg.numerics.output_period_s, MruSpec.from_config(cfg))

    def reset(self) -> None:
        """Forget the MRU's history (a new session)."""
        self.mru.reset()

    def save_state(self) -> Any:
        """The MRU's state, to go with ``Simulator.save_state``."""
        return self.mru.save_state()

    def restore_state(self, state: Any) -> None:
        """Back to :meth:`save_state` (None: as at the start), with ``Simulator.restore_state``."""
        self.mru.restore_state(state)

    def measure(self, out: StepOutputs) -> dict[str, float]:
        """Every measurement of one period (keys :data:`MEASUREMENT_KEYS`)."""
        return {**surface(out), **self.mru.measure(out)}
