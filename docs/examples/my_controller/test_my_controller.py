import numpy as np


def test_my_controller(lockstep_sim):
    sim = lockstep_sim(
        wait_for=["rotary_speed_cmd"],
        duration_s=5.0,
        config_file="my_case.yaml",  # a relative path: from this test's folder
        overrides=["numerics.element_length_m=100"],
    )
    sim.start_node(["python3", "my_controller.py"], {"speed_rad_s": 6.0, "gain": 0.5})
    sim.run(timeout_s=120)  # fails with the node's own error line if anything goes wrong
    rec = sim.record()  # drillstring_sim.analysis.loader.Record
    # it never asked the top drive for more than the plant's slew (3 rad/s^2 x 10 ms)
    assert np.max(np.abs(np.diff(rec.rotary_speed_cmd_raw_rad_s))) <= 0.03 + 1e-9
    # up to speed after the 2 s ramp, and held there
    assert abs(rec.top_drive_speed_rad_s[-100:].mean() - 6.0) < 0.3
