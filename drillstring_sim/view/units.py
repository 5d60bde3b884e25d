"""SI and oilfield units of the dashboard (no ROS, no web library).

The node publishes SI (N, N m, rad/s, m, m/s, Pa). A driller reads hook load and WOB in klbf,
torque in kft-lbf (kilo foot-pounds), speeds in rpm, lengths in ft and ROP in ft/h. Every
conversion here is a factor (no offsets), so a strip chart in either system is the same data
scaled. The factors are the exact definitions of the international foot and pound (NIST SP 811,
appendix B: 1 ft = 0.3048 m, 1 lbf = 4.4482216152605 N, 1 psi = 6894.757293168 Pa); rpm is
2 pi / 60 rad/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

FT_M = 0.3048  # m per international foot (exact)
LBF_N = 4.4482216152605  # N per pound-force (exact: 0.45359237 kg x 9.80665 m/s^2)
PSI_PA = 6894.757293168  # Pa per psi (lbf / in^2)
RPM_RAD_S = 2.0 * math.pi / 60.0  # rad/s per rpm

SYSTEMS: tuple[str, ...] = ("si", "oilfield")
DEFAULT_SYSTEM = "si"


@dataclass(frozen=True)
class Unit:
    """How one SI quantity is shown: ``label`` and ``per_si`` (shown = SI value x per_si)."""

    label: str
    per_si: float
    digits: int  # decimals shown in a readout

    def show(self, si_value: float) -> float:
        """The SI value in this unit."""
        return si_value * self.per_si

    def to_si(self, shown: float) -> float:
        """A value typed in this unit, back in SI."""
        return shown / self.per_si

    def format(self, si_value: float) -> str:
        """``"80.0 kN"``; ``"-"`` for a missing (NaN, None) value."""
        if si_value is None or not math.isfinite(si_value):
            return f"- {self.label}"
        return f"{self.show(si_value):.{self.digits}f} {self.label}"


# quantity -> (SI display unit, oilfield display unit). SI shows kN and kN m: newtons of a
# 900 kN hook load are unreadable on a rig screen.
QUANTITIES: dict[str, tuple[Unit, Unit]] = {
    "force": (Unit("kN", 1e-3, 1), Unit("klbf", 1.0 / (1000.0 * LBF_N), 1)),
    "torque": (Unit("kN m", 1e-3, 2), Unit("kft-lbf", 1.0 / (1000.0 * LBF_N * FT_M), 2)),
    "speed": (Unit("rad/s", 1.0, 2), Unit("rpm", 1.0 / RPM_RAD_S, 1)),
    "length": (Unit("m", 1.0, 3), Unit("ft", 1.0 / FT_M, 2)),
    "depth": (Unit("m", 1.0, 2), Unit("ft", 1.0 / FT_M, 1)),
    "rate": (Unit("m/h", 3600.0, 2), Unit("ft/h", 3600.0 / FT_M, 1)),
    "pressure": (Unit("MPa", 1e-6, 1), Unit("psi", 1.0 / PSI_PA, 0)),
    "fraction": (Unit("%", 100.0, 0), Unit("%", 100.0, 0)),
    "ratio": (Unit("", 1.0, 2), Unit("", 1.0, 2)),
}


def check_system(system: str) -> str:
    """``system`` if it is a known unit system, else ValueError naming the known ones."""
    if system not in SYSTEMS:
        raise ValueError(f"unknown unit system {system!r} (known: {', '.join(SYSTEMS)})")
    return system


def unit(quantity: str, system: str) -> Unit:
    """The display unit of ``quantity`` (a key of :data:`QUANTITIES`) in ``system``."""
    try:
        si, oil = QUANTITIES[quantity]
    except KeyError:
        raise ValueError(
            f"unknown quantity {quantity!r} (known: {', '.join(QUANTITIES)})"
        ) from None
    return si if check_system(system) == "si" else oil


def rpm(rad_s: float) -> float:
    """rad/s -> rpm."""
    return rad_s / RPM_RAD_S


def speed_text(rad_s: float, system: str) -> str:
    """A rotary speed as a driller reads it: rpm beside rad/s (the order by ``system``)."""
    if rad_s is None or not math.isfinite(rad_s):
        return "- rpm (- rad/s)" if system == "oilfield" else "- rad/s (- rpm)"
    if check_system(system) == "oilfield":
        return f"{rpm(rad_s):.1f} rpm ({rad_s:.2f} rad/s)"
    return f"{rad_s:.2f} rad/s ({rpm(rad_s):.1f} rpm)"
