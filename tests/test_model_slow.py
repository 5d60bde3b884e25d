"""The paper's §3.3 result on a 240 s record (slow: ~1 min at ~5x real time on a quiet
machine; run with ``pytest -m slow tests/test_model_slow.py``).

Default configuration (Tables 4-6, §3.3 with SL = 15 m: heave 0.5 m at 11.2 s, drift S0 = 20 m,
SL = 15 m, TL = 80 s, current and waves on, 10 m elements). ORACLES.md: the WOB component at the
heave frequency reads about 7.53 kN in the 240 s single-sided amplitude spectrum (rectangular
window, bin 0.0875 Hz), tolerance 15 %; WOB peaks at 0.0125 Hz (drift) and 0.0875 Hz (heave).
"""

from __future__ import annotations

import numpy as np
import pytest

from drillstring_sim.analysis.spectrum import amplitude_spectrum, spectral_peaks
from drillstring_sim.config import load_config
from drillstring_sim.model import Simulator

pytestmark = [pytest.mark.slow, pytest.mark.timeout(1500)]


@pytest.fixture(scope="module")
def record_240s() -> dict[str, np.ndarray]:
    cfg = load_config(None, ["numerics.element_length_m=10", "numerics.record_length_s=240"])
    sim = Simulator(cfg)
    n = round(cfg.numerics.record_length_s / sim.output_period_s)
    wob = np.empty(n)
    t = np.empty(n)
    for k in range(n):
        out = sim.advance()
        wob[k] = out.wob_n
        t[k] = out.t_s
    return {"t": t, "wob": wob, "dt": np.array(sim.output_period_s)}


def test_wob_heave_component_in_240s_spectrum(record_240s: dict[str, np.ndarray]) -> None:
    t, wob, dt = record_240s["t"], record_240s["wob"], float(record_240s["dt"])
    assert t[-1] == pytest.approx(240.0, abs=1e-6) and wob.size == 24000
    freq, amp = amplitude_spectrum(wob, dt)
    k = int(np.argmin(np.abs(freq - 0.0875)))
    assert freq[k] == pytest.approx(0.0875, abs=1e-9)  # bin 21 of a 240 s record
    print(f"WOB amplitude at {freq[k]:.4f} Hz: {amp[k]:.1f} N (oracle 7530 N)")
    # ORACLES.md (paper §3.3/3.4): 7.53 kN at 0.0875 Hz, tolerance 15 %
    assert amp[k] == pytest.approx(7.53e3, rel=0.15), f"WOB at 0.0875 Hz: {amp[k]:.1f} N"


def test_wob_drift_and_heave_peaks(record_240s: dict[str, np.ndarray]) -> None:
    freq, amp = amplitude_spectrum(record_240s["wob"], float(record_240s["dt"]))
    peaks = spectral_peaks(freq, amp, n=4, fmax_hz=2.0)
    found = [p["freq_hz"] for p in peaks]
    print("largest WOB peaks:", [(round(p["freq_hz"], 4), round(p["amp"], 1)) for p in peaks])
    # ORACLES.md (paper §3.3): WOB spectral peaks at 0.0125 Hz (drift) and 0.0875 Hz (heave)
    assert any(abs(f - 0.0125) < 1e-6 for f in found), found
    assert any(abs(f - 0.0875) < 1e-6 for f in found), found
