"""The in-process closed loop (drillstring_sim.closedloop) against the ROS lockstep, bit for bit.

The ROS run is the reference: sim_node in a synchronous lockstep with softtorque_node and
ahc_node, started through their production entry points on a private domain (the
``lockstep_sim`` fixture). The in-process loop runs the same laws with the same parameters on the
same configuration, and every command the model was given, every command the controllers
published and every output message of every period (serialised) must be the same bytes.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from drillstring_sim import config as config_mod
from drillstring_sim.closedloop import ClosedLoop, LoopSample, reference_laws
from drillstring_sim.control import SampledController
from drillstring_sim.control.reference import REFERENCE_CONTROLLERS, reference_controller
from drillstring_sim.model import Simulator, SolverError, StepInputs

REPO = Path(__file__).resolve().parents[1]
COARSE = ["numerics.element_length_m=100"]
# sim_node's model overrides at its default publish_rate_hz (node/params.py model_overrides)
NODE_PERIOD = [f"numerics.output_period_s={1.0 / 100.0!r}"]
# a parameter other than its default on each law, and a nameplate that is not the plant's:
# both travel the same way to the ROS nodes and to the in-process laws
CONTROLLERS = [
    ("softtorque_node", {"impedance_factor": 1.5}),
    ("ahc_node", {"nameplate_factors": ["compensator.initial_pressure_pa=1.2"]}),
]
# an MRU that is not ideal (measurements.py's sensor model): noise, delay and bias travel the
# same way through both loops
SENSORS = ["sensors.mru_noise_m=0.01", "sensors.mru_delay_s=0.05", "sensors.mru_bias_m_per_h=0.5"]


def _in_process(overrides: list[str], periods: int) -> list[LoopSample]:
    cfg = config_mod.load_config(None, [*overrides, *NODE_PERIOD])
    loop = ClosedLoop(Simulator(cfg), reference_laws(cfg, CONTROLLERS))
    samples: list[LoopSample] = []
    loop.run(periods, samples.append)
    return samples


def _serialised(messages) -> list[bytes]:
    from rclpy.serialization import serialize_message

    return [bytes(serialize_message(m)) for m in messages]


def _poses(msg) -> list[tuple]:
    return [
        (
            p.header.stamp.sec,
            p.header.stamp.nanosec,
            p.pose.position.x,
            p.pose.position.y,
            p.pose.position.z,
        )
        for p in msg.poses
    ]


def test_in_process_loop_equals_the_ros_lockstep_bit_for_bit(lockstep_sim) -> None:
    from drillstring_sim import topics as tp
    from drillstring_sim.bag import read_bag
    from drillstring_sim.measurements import RigMeasurements
    from drillstring_sim.node.motion import MotionReference
    from drillstring_sim.node.session import step_inputs_row

    duration_s, periods = 3.0, 300
    sim = lockstep_sim(
        overrides=[*COARSE, *SENSORS],
        wait_for=["rotary_speed_cmd", "compensator/force_cmd"],
        duration_s=duration_s,
    )
    for node, params in CONTROLLERS:
        sim.start_node(node, params)
    assert sim.run(timeout_s=240) == 0, sim.sim.output()[-2000:]
    assert sim.lockstep_timeouts == 0
    bag = read_bag(sim.bag())

    samples = _in_process([*COARSE, *SENSORS], periods)
    assert len(samples) == periods

    # what advance() was given, period by period (NaN: the embedded value)
    rows = np.array([list(m.data) for m in bag["/sim/step_inputs"].messages])
    t_start = [0.0] + [s.out.t_s for s in samples[:-1]]
    mine = np.array([step_inputs_row(t, s.applied) for t, s in zip(t_start, samples, strict=True)])
    assert rows.shape == mine.shape
    assert np.array_equal(rows, mine, equal_nan=True)

    # every command the controllers published: the initial one (offered until the first sample,
    # perhaps more than once), then one answer per sample (the last perhaps after the stop)
    for topic, key in (
        ("/rotary_speed_cmd", "rotary_speed_cmd_rad_s"),
        ("/compensator/force_cmd", "compensator_force_cmd_n"),
    ):
        sent = [float(m.data) for m in bag[topic].messages]
        expected = [samples[0].applied[tp_field(key)]] + [s.commands[key] for s in samples]
        # (the initial command repeated ``extra`` times; the first answer may equal it, e.g. a
        # top drive that starts from rest under its slew limit)
        extra = next(
            (
                j
                for j in range(len(sent))
                if all(x == expected[0] for x in sent[:j]) and sent[j:] == expected[: len(sent) - j]
            ),
            None,
        )
        assert extra is not None, (topic, sent[:5], expected[:5])
        assert len(sent) - extra in (periods, periods + 1), topic

    # every output message of every period, serialised, the same bytes
    profile_every = 10  # sim_node: publish_rate_hz 100 / profile_rate_hz 10
    by_topic: dict[str, list] = {}
    cfg = config_mod.load_config(None, [*COARSE, *SENSORS, *NODE_PERIOD])
    mru = MotionReference(0.01, RigMeasurements.from_config(cfg).mru.spec)
    motion: list[bytes] = []
    for s in samples:
        for name, msg in tp.outputs_to_messages(
            s.out, include_profile=s.k % profile_every == 0, stamp_ns=s.stamp_ns
        ):
            by_topic.setdefault("/" + name, []).append(msg)
        motion.append(mru.encode(s.out, s.stamp_ns))
    assert len(by_topic) >= 18
    for name, msgs in by_topic.items():
        got = bag[name]
        assert list(got.t_ns) == [s.stamp_ns for s in samples][:: 1 if len(msgs) == periods else 10]
        if name == "/seawater/lateral_profile":  # the node's PathEncoder pads otherwise
            assert [_poses(m) for m in got.messages] == [_poses(m) for m in msgs]
        else:
            assert _serialised(got.messages) == _serialised(msgs), name
    assert _serialised(bag["/platform/motion"].messages) == motion
    # and the measurements the laws saw are the node's conversion of those messages
    js = bag["/joint_states"].messages[-1]
    last = samples[-1].measurements
    assert last["top_drive_speed_rad_s"] == js.velocity[0]
    assert last["surface_torque_nm"] == js.effort[0]
    assert last["stroke_m"] == js.position[2] and last["hook_load_n"] == js.effort[2]
    odo = bag["/platform/motion"].messages[-1]
    assert last["heave_m"] == odo.pose.pose.position.z
    assert last["heave_velocity_m_s"] == odo.twist.twist.linear.z


def tp_field(key: str) -> str:
    from drillstring_sim.closedloop import COMMAND_INPUTS

    return COMMAND_INPUTS[key]


# -- the loop's contract, without ROS ---------------------------------------------------------


class _Echo(SampledController):
    """Commands the rotary speed 1 + the number of samples seen (to read the contract)."""

    MEASUREMENTS = ("top_drive_speed_rad_s",)
    COMMANDS = ("rotary_speed_cmd_rad_s",)

    def __init__(self, value: float | None = None) -> None:
        super().__init__()
        self.n = 0
        self.value = value

    def _reset_law(self) -> None:
        self.n = 0

    def _initial_command(self) -> dict[str, float]:
        return {"rotary_speed_cmd_rad_s": 1.0}

    def _law(self, dt_s, m):
        self.n += 1
        v = 1.0 + self.n if self.value is None else self.value
        return {"rotary_speed_cmd_rad_s": v}


@pytest.fixture(scope="module")
def coarse_cfg():
    return config_mod.load_config(None, [*COARSE, "numerics.output_period_s=0.01"])


def test_the_command_of_sample_k_is_applied_over_period_k_plus_1(coarse_cfg) -> None:
    loop = ClosedLoop(Simulator(coarse_cfg), [_Echo()])
    samples: list[LoopSample] = []
    loop.run(5, samples.append)
    assert [s.applied["rotary_speed_rad_s"] for s in samples] == [1.0, 2.0, 3.0, 4.0, 5.0]
    assert [s.commands["rotary_speed_cmd_rad_s"] for s in samples] == [2.0, 3.0, 4.0, 5.0, 6.0]
    assert [s.k for s in samples] == list(range(5))
    # stamps and sample times as the node's: round(t * 1e9) ns, read back as ns * 1e-9
    assert all(s.stamp_ns == round(s.out.t_s * 1e9) and s.t_s == s.stamp_ns * 1e-9 for s in samples)
    assert loop.periods == 5 and loop.rejected_commands == 0


def test_without_controllers_the_loop_is_the_open_model(coarse_cfg) -> None:
    plain = Simulator(coarse_cfg)
    loop = ClosedLoop(Simulator(coarse_cfg), [])
    for _ in range(20):
        a, b = plain.advance(), loop.step()
        assert (a.t_s, a.wob_n, a.bit_speed_rad_s, a.stroke_m) == (
            b.t_s,
            b.wob_n,
            b.bit_speed_rad_s,
            b.stroke_m,
        )


@pytest.mark.parametrize("bad", [math.nan, math.inf, 30.0, -26.0])
def test_a_bad_command_is_counted_and_the_last_good_one_held(coarse_cfg, bad: float) -> None:
    loop = ClosedLoop(Simulator(coarse_cfg), [_Echo(bad)])
    loop.step()
    loop.step()
    assert loop.rejected_commands == 2
    assert loop.held["rotary_speed_rad_s"] == 1.0  # the initial command stays in force
    assert "rotary_speed_rad_s" in loop.last_rejection
    assert loop.last is not None and loop.last.applied["rotary_speed_rad_s"] == 1.0


def test_inputs_given_per_period_are_checked_and_nothing_is_stepped_on_error(coarse_cfg) -> None:
    loop = ClosedLoop(Simulator(coarse_cfg), [_Echo()])
    t0 = loop.t_s
    for inputs, text in (
        ({"rotary_speed_rad_s": 3.0}, "commanded by a control law"),
        ({"heave": 1.0}, "not a plant input"),
        ({"compensator_force_n": math.nan}, "not finite"),
        ({"heave_m": 99.0}, "outside"),
    ):
        with pytest.raises(ValueError, match=text):
            loop.step(inputs)
    assert loop.periods == 0 and loop.t_s == t0
    out = loop.step({"compensator_force_n": 1000.0})
    assert out.compensator_force_cmd_n != 0.0 and loop.last.applied["compensator_force_n"] == 1e3


def test_two_laws_on_one_input_or_an_unknown_command_are_refused(coarse_cfg) -> None:
    with pytest.raises(ValueError, match="both command rotary_speed_rad_s"):
        ClosedLoop(Simulator(coarse_cfg), [_Echo(), _Echo()])

    class _Odd(_Echo):
        COMMANDS = ("block_velocity_cmd",)

    with pytest.raises(ValueError, match="drives no plant input"):
        ClosedLoop(Simulator(coarse_cfg), [_Odd()])


def test_a_solver_failure_or_a_non_finite_output_raises_solver_error(coarse_cfg) -> None:
    real = Simulator(coarse_cfg)

    class _Fails:
        cfg = real.cfg
        input_limits = real.input_limits
        t_s = 0.0
        nan = False

        def advance(self, inputs: StepInputs):
            if not self.nan:
                raise SolverError("diverged (test)", 0.01)
            out = real.advance(inputs)
            out.wob_n = math.nan
            return out

    plant = _Fails()
    loop = ClosedLoop(plant, [_Echo()])
    with pytest.raises(SolverError, match="diverged"):
        loop.step()
    plant.nan = True
    with pytest.raises(SolverError, match="non-finite outputs"):
        loop.step()
    assert loop.periods == 0


def test_the_loop_measures_through_measurements_py_with_the_sensor_model() -> None:
    from drillstring_sim.measurements import RigMeasurements

    cfg = config_mod.load_config(None, [*COARSE, *SENSORS, *NODE_PERIOD])
    loop = ClosedLoop(Simulator(cfg), [_Echo()])
    rig = RigMeasurements.from_config(cfg)
    heave = []
    for _ in range(30):
        out = loop.step()
        assert loop.last.measurements == rig.measure(out)
        heave.append(loop.last.measurements["heave_m"] - out.heave_m)
    assert max(abs(h) for h in heave) > 1e-3  # the MRU's noise, delay and bias are in it
    loop.start()  # a new run: the MRU's history is forgotten (zero rate in its first period)
    assert loop.rig.mru.save_state() == ((), None)


def test_the_nodes_declare_the_reference_parameters() -> None:
    """One table (control/parameters.py): the nodes declare it, the in-process laws take its
    law parameters and accept (and ignore) the nodes' sampling ones."""
    from drillstring_sim.control.parameters import NODE_PARAMETERS
    from drillstring_sim.control.reference import NAMEPLATE_PARAMETER, SAMPLING_PARAMETERS
    from drillstring_sim.node.controllers import AhcNode, SoftTorqueNode

    for node in (SoftTorqueNode, AhcNode):
        ref = REFERENCE_CONTROLLERS[node.NODE_NAME]
        declared = {p.name: p for p in NODE_PARAMETERS[node.NODE_NAME]}
        assert {**ref.parameters, **SAMPLING_PARAMETERS} == {
            k: p for k, p in declared.items() if k != NAMEPLATE_PARAMETER
        }
        assert NAMEPLATE_PARAMETER in declared
        assert node.COMMAND_KEY == ref.command


@pytest.mark.parametrize(
    ("name", "params", "text"),
    [
        ("softtorque_node", {"impedance_factr": 2.0}, "unknown parameter 'impedance_factr'"),
        ("softtorque_node", {"impedance_factor": 50.0}, "outside [0.1, 20]"),
        ("softtorque_node", {"impedance_factor": "2"}, "must be a number"),
        ("ahc_node", {"nameplate_factors": ["compensator.initial_pressure_pa"]}, "entry"),
        ("ahc_node", {"nameplate_factors": ["compensator.pressure=1.2"]}, "not a number of"),
        ("softtorque_node", {"accel_max_rad_s2": 50.0}, "exceeds the plant's limit"),
        ("ahc_node", {"feedforward_gain": math.nan}, "outside"),
        ("ahc_node", {"max_sample_age_s": 0.0}, "outside"),
        ("pid_node", {}, "no reference control law 'pid_node'"),
    ],
)
def test_reference_parameters_are_checked(coarse_cfg, name, params, text) -> None:
    with pytest.raises(ValueError) as info:
        reference_laws(coarse_cfg, [(name, params)])
    assert text in str(info.value)


def test_reference_laws_take_the_given_parameters(coarse_cfg) -> None:
    (law,) = reference_laws(coarse_cfg, [("softtorque_node", {"impedance_factor": 2.0})])
    default = reference_controller("softtorque_node").build(config_mod.to_dict(coarse_cfg))
    assert law.gains.impedance_nm_s_rad == pytest.approx(2.0 * default.gains.impedance_nm_s_rad)
    # the sampling parameters of the nodes are accepted and mean nothing in process
    reference_laws(coarse_cfg, [("ahc_node", {"max_sample_age_s": 2.0})])
    # nameplate factors: the law tuned from the scaled nameplate, as the node tunes it
    from drillstring_sim.control import with_nameplate_factors

    factors = {"compensator.initial_pressure_pa": 1.2, "compensator.damping_coefficient": 0.7}
    (ahc,) = reference_laws(
        coarse_cfg, [("ahc_node", {"nameplate_factors": [f"{k}={v}" for k, v in factors.items()]})]
    )
    scaled = with_nameplate_factors(config_mod.to_dict(coarse_cfg), factors)
    assert ahc.gains == reference_controller("ahc_node").build(scaled).gains
