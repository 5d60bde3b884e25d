"""The closed loop in one process: control laws of control/ on the model, through sim_node's
sampled-data contract.

``ClosedLoop(sim, controllers)`` steps a :class:`~drillstring_sim.model.Simulator` one output
period at a time and closes the loop through plain :class:`~drillstring_sim.control.
SampledController` objects, exactly as ``sim_node`` in a synchronous lockstep does with the
controller nodes (docs/controllers.md, "The loop"):

1. before the first period every controller's :meth:`initial_command` is the command in force
   (the nodes offer it before the first sample; the lockstep steps period 0 with it);
2. period ``k`` is advanced with the command in force on each input (the newest accepted one,
   held) and the configuration's embedded values for the inputs nobody commands;
3. its outputs become the rig's measurements through :mod:`drillstring_sim.measurements` (the
   module ``joint_states`` and ``platform/motion`` are made by: the surface signals, the MRU
   with the configuration's sensor model), stamped ``time_base_ns + round(t_s * 1e9)`` as the
   node stamps them; the sample time a controller sees is that stamp times ``1e-9`` (the
   nodes' reading of a header stamp);
4. each controller's ``update(t, measurements)`` gives the commands applied over period
   ``k + 1``. A command is checked as the node checks an input message (finite, within the
   configuration's input ranges ``Simulator.input_limits.range_abs``): a refused one is counted
   (``rejected_commands``, ``last_rejection``) and the command in force stays.

The same configuration, laws and parameters give the same commands and outputs, bit for bit, as
the ROS lockstep (tests/test_closedloop.py runs a scenario both ways). Plant inputs that no
controller commands may be given per period to :meth:`ClosedLoop.step` (an agent's action, a
prescribed heave): they are checked the same way and applied over that period.

A model failure (``SolverError``, also for non-finite outputs, as the node's stepping loop
ends on them) propagates from :meth:`step`; the loop is then at the state before the period
(the simulator's) and may be stepped again only after the caller restores a state.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from drillstring_sim.control import SampledController
from drillstring_sim.measurements import RigMeasurements
from drillstring_sim.model import SolverError, StepInputs, StepOutputs

__all__ = [
    "COMMAND_INPUTS",
    "ClosedLoop",
    "LoopSample",
    "sample_time_s",
    "stamp_ns",
]

#: control-law command key -> the plant input (StepInputs field) it drives, as the node's
#: command topics do (rotary_speed_cmd, compensator/force_cmd)
COMMAND_INPUTS: dict[str, str] = {
    "rotary_speed_cmd_rad_s": "rotary_speed_rad_s",
    "compensator_force_cmd_n": "compensator_force_n",
}
_INPUT_FIELDS = ("heave_m", "drift_x_m", "drift_y_m", "rotary_speed_rad_s", "compensator_force_n")


def stamp_ns(t_s: float, time_base_ns: int = 0) -> int:
    """The stamp of a model time, as sim_node stamps it (``time_base_ns`` 0 in lockstep)."""
    return time_base_ns + round(t_s * 1e9)


def sample_time_s(t_ns: int) -> float:
    """A stamp as a control law's sample time (the controller nodes' reading of it)."""
    return t_ns * 1e-9


@dataclass
class LoopSample:
    """One period of the loop: what was applied, what came out, what the laws answered."""

    k: int  # period index from 0
    applied: dict[str, float]  # the StepInputs fields advance() was given (others embedded)
    out: StepOutputs
    stamp_ns: int
    t_s: float  # the sample time the laws saw
    measurements: dict[str, float]
    commands: dict[str, float] = field(default_factory=dict)  # law key -> value (for k + 1)


def _finite_outputs(out: StepOutputs) -> bool:
    total = 0.0
    for value in (
        out.wob_n,
        out.bit_speed_rad_s,
        out.bit_torque_nm,
        out.top_tension_n,
        out.top_torque_nm,
        out.stroke_m,
        out.rotary_speed_rad_s,
        out.top_displacement_m,
        out.monitor_speed_rad_s,
    ):
        total += value
    return math.isfinite(total)


class ClosedLoop:
    """Control laws closing the loop on a simulator in this process (module docstring).

    ``sim``: a :class:`~drillstring_sim.model.Simulator` (at the state to start from);
    ``controllers``: :class:`~drillstring_sim.control.SampledController` objects, each
    commanding inputs of :data:`COMMAND_INPUTS` that no other commands; ``time_base_ns``: the
    stamps' time base (0, as in lockstep); ``measurements``: the rig's measurements (default
    ``measurements.RigMeasurements.from_config(sim.cfg)``: the sensor model of the
    configuration, as sim_node's), an object with ``measure(out) -> dict`` and ``reset()``.
    ValueError for a law with an unknown command or two laws on one input.
    """

    def __init__(
        self,
        sim: Any,
        controllers: Sequence[SampledController] = (),
        *,
        time_base_ns: int = 0,
        measurements: Any = None,
    ) -> None:
        self.sim = sim
        self.controllers = tuple(controllers)
        self.time_base_ns = int(time_base_ns)
        self.rig = RigMeasurements.from_config(sim.cfg) if measurements is None else measurements
        self._routes: list[tuple[SampledController, tuple[tuple[str, str], ...]]] = []
        owner: dict[str, SampledController] = {}
        for law in self.controllers:
            routes = []
            for key in law.COMMANDS:
                if key not in COMMAND_INPUTS:
                    raise ValueError(
                        f"{type(law).__name__} commands {key!r}, which drives no plant input "
                        f"(known: {', '.join(COMMAND_INPUTS)})"
                    )
                target = COMMAND_INPUTS[key]
                if target in owner:
                    raise ValueError(
                        f"{type(law).__name__} and {type(owner[target]).__name__} both command "
                        f"{target}"
                    )
                owner[target] = law
                routes.append((key, target))
            self._routes.append((law, tuple(routes)))
        self.commanded = frozenset(owner)  # the inputs the laws command
        self._limits = dict(sim.input_limits.range_abs)
        self.periods = 0
        self.rejected_commands = 0
        self.last_rejection = ""
        self.last: LoopSample | None = None
        self.held: dict[str, float] = {}  # StepInputs field -> the command in force
        self.start()

    # state -------------------------------------------------------------------------------

    def start(self) -> None:
        """(Re)start the sampling: every law reset, its initial command in force, the
        measurements' memory cleared, no command held but those, the counters at 0. Called by
        the constructor; call it again after restoring the simulator's state to start a new
        run from there."""
        self.periods = 0
        self.rejected_commands = 0
        self.last_rejection = ""
        self.held = {}
        self.measure_reset()
        for law, routes in self._routes:
            law.reset()
            initial = law.initial_command()
            for key, target in routes:
                self._accept(target, initial[key])
        self.last = None

    def measure_reset(self) -> None:
        """Clear the measurement conversion's memory (the MRU's previous sample)."""
        self.rig.reset()

    @property
    def t_s(self) -> float:
        """The model time (s)."""
        return float(self.sim.t_s)

    def _accept(self, target: str, value: Any) -> bool:
        """Check a command as sim_node checks an input message; hold it if it passes."""
        try:
            x = float(value)
        except (TypeError, ValueError):
            return self._reject(f"{target} {value!r} is not a number")
        if not math.isfinite(x):
            return self._reject(f"{target} is {x} (not finite)")
        limit = self._limits.get(target, math.inf)
        if abs(x) > limit:
            return self._reject(f"{target} {x:g} is outside [-{limit:g}, {limit:g}]")
        self.held[target] = x
        return True

    def _reject(self, text: str) -> bool:
        self.rejected_commands += 1
        self.last_rejection = text
        return False

    # stepping ----------------------------------------------------------------------------

    def step(self, inputs: Mapping[str, float] | None = None) -> StepOutputs:
        """Advance one output period (module docstring) and return its outputs.

        ``inputs``: values of plant inputs that no law commands, for this period (StepInputs
        field names); ValueError for an unknown field, one a law commands, or a value that is
        not finite or outside the configuration's input range (nothing is stepped then).
        ``SolverError`` when the model fails (also on non-finite outputs)."""
        fields = dict(self.held)
        if inputs:
            for name, value in inputs.items():
                if name not in _INPUT_FIELDS:
                    raise ValueError(
                        f"{name!r} is not a plant input (inputs: {', '.join(_INPUT_FIELDS)})"
                    )
                if name in self.commanded:
                    raise ValueError(f"{name} is commanded by a control law of this loop")
                x = float(value)
                limit = self._limits.get(name, math.inf)
                if not math.isfinite(x) or abs(x) > limit:
                    raise ValueError(f"{name} = {value!r} is not finite or outside ±{limit:g}")
                fields[name] = x
        out = self.sim.advance(StepInputs(**fields))
        if not _finite_outputs(out):
            raise SolverError(f"non-finite outputs at t = {out.t_s:.3f} s", float(out.t_s))
        k = self.periods
        self.periods += 1
        t_ns = self.time_base_ns + round(out.t_s * 1e9)
        t = t_ns * 1e-9
        m = self.rig.measure(out)
        sample = LoopSample(k, fields, out, t_ns, t, m)
        for law, routes in self._routes:
            before = law.rejected
            command = law.update(t, m)
            if law.rejected != before:  # the node publishes nothing for a refused sample
                continue
            for key, target in routes:
                value = command[key]
                sample.commands[key] = value
                self._accept(target, value)
        self.last = sample
        # the refresh the next period would start with, now (the same bits; as sim_node)
        self.sim.refresh_ahead()
        return out

    def run(
        self,
        n_periods: int,
        on_output: Callable[[LoopSample], None] | None = None,
    ) -> float:
        """Step ``n_periods`` periods, calling ``on_output(sample)`` after each; returns the
        wall time of the stepping (s)."""
        t0 = time.perf_counter()
        for _ in range(int(n_periods)):
            self.step()
            if on_output is not None:
                assert self.last is not None
                on_output(self.last)
        return time.perf_counter() - t0
