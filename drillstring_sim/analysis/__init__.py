"""Analysis of simulator records: spectra, stick-slip metrics, Poincare maps, figures.

A record (:mod:`.loader`) comes from a bag or from the model's outputs; the metrics, spectra and
figures work on it alone. The sub-command ``analyze`` (one bag -> figures + metrics.json) is
:mod:`drillstring_sim.analysis.cli`. This room imports nothing of ours but bag/ (to read a
recording): no model, no ROS, no configuration beyond what a caller hands it. Validation against
the paper (``validate``) is the layer above, :mod:`drillstring_sim.validation`.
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
