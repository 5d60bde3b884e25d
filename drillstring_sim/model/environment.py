"""Platform motion (eqs 40-41), sea current (A27) and Airy waves (A28, MODEL_NOTES.md §6-7)."""

from __future__ import annotations

import math
import warnings

import numpy as np

from ._jit import njit


def drift_offset(
    t_s: float, mean_m: float, amplitude_m: float, period_s: float, phase_rad: float
) -> tuple[float, float, float]:
    """Eq 40: S(t) = S0 + SL sin(2 pi t / TL - alpha_L); returns (S, dS/dt, d2S/dt2)."""
    if amplitude_m == 0.0:
        return mean_m, 0.0, 0.0
    om = 2.0 * math.pi / period_s
    ph = om * t_s - phase_rad
    return (
        mean_m + amplitude_m * math.sin(ph),
        amplitude_m * om * math.cos(ph),
        -amplitude_m * om * om * math.sin(ph),
    )


def heave_motion(
    t_s: float, amplitude_m: float, period_s: float, phase_rad: float
) -> tuple[float, float, float]:
    """Eq 41: platform heave h_s sin(w t + phase), up positive; returns (h, dh/dt, d2h/dt2)."""
    if amplitude_m == 0.0:
        return 0.0, 0.0, 0.0
    om = 2.0 * math.pi / period_s
    ph = om * t_s + phase_rad
    return (
        amplitude_m * math.sin(ph),
        amplitude_m * om * math.cos(ph),
        -amplitude_m * om * om * math.sin(ph),
    )


# The same functions compiled, for the input path of the compiled stepping loop
# (stepping.input_kinematics, which Simulator._kin_at uses too).
drift_offset_jit = njit(drift_offset)
heave_motion_jit = njit(heave_motion)


def current_speed(
    z_m: np.ndarray,
    water_depth_m: float,
    tidal_surface_speed_m_s: float,
    wind_speed_m_s: float,
    wind_factor: float,
    ekman_depth_m: float,
) -> np.ndarray:
    """A27: wind-driven part k_w v_w (M - z)/M above the Ekman depth M plus the tidal part
    v_d ((H - z)/H)^(1/7) down to the seabed; zero below the mudline."""
    z = np.asarray(z_m, dtype=float)
    rel = np.clip((water_depth_m - z) / water_depth_m, 0.0, 1.0)
    tidal = tidal_surface_speed_m_s * rel ** (1.0 / 7.0)
    wind = wind_factor * wind_speed_m_s * np.clip((ekman_depth_m - z) / ekman_depth_m, 0.0, 1.0)
    return np.where(z <= water_depth_m, tidal + wind, 0.0)


def wave_number(period_s: float, depth_m: float, gravity_m_s2: float) -> float:
    """Solve the linear dispersion relation w^2 = g k tanh(k h) for k (rad/m) by Newton.

    MODEL_NOTES.md §7: the printed wavelength 10.2 m is impossible for an 11.2 s wave; the default
    wavelength comes from this relation (195.85 m for 11.2 s in 1200 m of water)."""
    om2 = (2.0 * math.pi / period_s) ** 2
    k = om2 / gravity_m_s2  # deep-water guess
    for _ in range(100):
        th = math.tanh(k * depth_m)
        f = gravity_m_s2 * k * th - om2
        df = gravity_m_s2 * (th + k * depth_m * (1.0 - th * th))
        step = f / df
        k -= step
        if abs(step) < 1e-14 * k:
            break
    return k


def resolve_wave_number(
    period_s: float, depth_m: float, gravity_m_s2: float, wavelength_m: float | None
) -> float:
    """Wave number from an explicit wavelength (warning if it violates dispersion by > 5 %),
    or from the dispersion relation."""
    k_disp = wave_number(period_s, depth_m, gravity_m_s2)
    if wavelength_m is None:
        return k_disp
    k = 2.0 * math.pi / wavelength_m
    if abs(k - k_disp) > 0.05 * k_disp:
        warnings.warn(
            f"waves.wavelength_m = {wavelength_m} m violates the dispersion relation "
            f"(expected {2 * math.pi / k_disp:.2f} m for a {period_s} s wave in {depth_m} m)",
            stacklevel=2,
        )
    return k


@njit
def wave_depth_factor(z_m, k_rad_m, depth_m):
    """The depth factor cosh(k (h - z)) / sinh(k h) of A28, evaluated as
    (e^{-kz} + e^{-k(2h - z)}) / (1 - e^{-2kh}), which tends to the paper's e^{-kz}; zero below
    the seabed. A per-node constant (system.py stores it, issue 11)."""
    if z_m > depth_m:
        return 0.0
    return (math.exp(-k_rad_m * z_m) + math.exp(-k_rad_m * (2.0 * depth_m - z_m))) / (
        1.0 - math.exp(-2.0 * k_rad_m * depth_m)
    )


@njit
def wave_kinematics_scaled(decay, x_m, t_s, height_m, omega_rad_s, k_rad_m):
    """A28 (Airy, finite depth): horizontal particle velocity and acceleration at a point of
    depth factor ``decay`` (``wave_depth_factor`` of its depth below the still water level),
    horizontal position x along the wave direction:
    u = (w H / 2) cosh(k (h - z)) / sinh(k h) cos(k x - w t)."""
    if decay == 0.0:
        return 0.0, 0.0
    ph = k_rad_m * x_m - omega_rad_s * t_s
    amp = 0.5 * height_m * omega_rad_s * decay
    return amp * math.cos(ph), amp * omega_rad_s * math.sin(ph)
