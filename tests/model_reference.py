"""The reference run of issue 11 (shared by tests/data/make_model_reference.py and
tests/test_model_reference.py): the benchmark configuration for 20 s, sampled every 0.1 s."""

from __future__ import annotations

import numpy as np

DURATION_S = 20.0
SAMPLE_EVERY = 10  # output periods (0.01 s each) per stored sample
OVERRIDES = (
    "numerics.element_length_m=10.0",
    "numerics.dt_s=0.001",
    "numerics.output_period_s=0.01",
)
# The scalar outputs stored at every sample (StepOutputs fields).
FIELDS = (
    "t_s",
    "wob_n",
    "bit_torque_nm",
    "bit_angle_rad",
    "bit_speed_rad_s",
    "top_tension_n",
    "top_torque_nm",
    "stroke_m",
    "mid_seawater_u_m",
    "mid_seawater_v_m",
    "contact_force_max_n",
    "hole_lateral_max_m",
    "wall_torque_nm",
)


def run_reference() -> dict[str, np.ndarray]:
    """Run the reference configuration; returns the sampled outputs, the stick flag and the
    final displacement and velocity vectors."""
    from drillstring_sim.config import load_config
    from drillstring_sim.model import Simulator

    sim = Simulator(load_config(None, list(OVERRIDES)))
    n_out = round(DURATION_S / sim.output_period_s)
    rows, stick = [], []
    for k in range(n_out):
        out = sim.advance()
        if (k + 1) % SAMPLE_EVERY == 0:
            rows.append([float(getattr(out, f)) for f in FIELDS])
            stick.append(out.stick)
    st = sim.save_state()
    return {
        "fields": np.array(FIELDS),
        "samples": np.array(rows),
        "stick": np.array(stick),
        "d_final": st.d.copy(),
        "v_final": st.v.copy(),
    }
