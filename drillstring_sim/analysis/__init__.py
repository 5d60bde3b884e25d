"""Analysis of simulator records: spectra, stick-slip metrics, Poincare maps, figures.

Sub-commands ``analyze`` (one bag -> figures + metrics.json) and ``validate`` (the paper's
Section 3 cases -> docs/validation.md) live in :mod:`drillstring_sim.analysis.cli`.
"""

from drillstring_sim.analysis.spectrum import (
    amplitude_at,
    amplitude_spectrum,
    dominant_frequency,
    parabolic_peak,
    peak_table,
    refine_peak,
    refine_peaks,
    spectral_peaks,
)

__all__ = [
    "amplitude_at",
    "amplitude_spectrum",
    "dominant_frequency",
    "parabolic_peak",
    "peak_table",
    "refine_peak",
    "refine_peaks",
    "spectral_peaks",
]
