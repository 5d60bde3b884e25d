"""``DrillStringEnv``: a Gymnasium environment over the in-process closed loop.

The environment adds no physics: it is a :class:`~drillstring_sim.closedloop.ClosedLoop` on a
HIL scenario's configuration whose commands come from the agent. One ``step(action)`` is one
control period (``control_period_s``, default the output period, 10 ms): the action is applied
over that period (held, as a command topic's last value is), and the observation is what the rig
measures at its end, so that an agent is a sampled-data controller under the same contract as
the reference laws (docs/controllers.md). ``reset()`` puts the model back at its initial state
(bit-exact) and runs the first period with the task's neutral command (``options=
{"initial_action": a}`` for another), whose measurements are the first observation.

- action: the task's plant inputs in the plant's units (a Box of the configuration's input
  ranges: e.g. rad/s, N); wrap with ``gymnasium.wrappers.RescaleAction`` for [-1, 1];
- observation: the task's surface signals (float64, SI units, unbounded Box as MuJoCo's),
  plus the bit speed and the WOB with ``downhole=True`` (a rig with downhole data);
- reward: the task's default (:mod:`.tasks`), its weights overridable (``reward_weights``), or
  any ``reward_fn(outputs, action, env) -> float``; the mean over a control period's output
  periods;
- episode: ``episode_s`` of simulated time (default the scenario's ``duration_s``), then
  ``truncated``; a model failure ends it as ``terminated`` with ``info["error"]`` (the model
  is put back by the next ``reset``);
- ``reset(seed=...)``: deterministic. With ``randomize={"dotted.key": (low, high), ...}`` each
  reset draws those configuration values from the seeded ``np_random`` and rebuilds the model.
- ``controllers=[(node, params), ...]``: reference laws that keep closing the loop on the
  inputs the agent does not command (e.g. SoftTorque under an agent's heave compensation).

A bad action (wrong shape, NaN, outside the action space) raises ValueError naming it, before
anything is stepped: the simulator is untouched and the episode goes on. ``record()`` is the
episode as a :class:`~drillstring_sim.analysis.loader.Record`, ``kpis()`` the KPIs of
``drillstring-sim hil`` over the scenario's analysis window.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from drillstring_sim.envs.tasks import DOWNHOLE, TASKS, Task

__all__ = ["DrillStringEnv", "EpisodeOver"]


class EpisodeOver(RuntimeError):
    """``step()`` after the episode ended: call ``reset()``."""


def _scenario(value: Any) -> Any:
    from drillstring_sim.hil.scenario import Scenario, load_scenario

    if isinstance(value, Scenario):
        return value
    path = Path(value)
    if not path.is_file() and not path.suffix:  # a shipped scenario by name
        from drillstring_sim.config import default_config_path

        path = default_config_path().parent / "scenarios" / f"{value}.yaml"
    return load_scenario(path)


class DrillStringEnv(gym.Env[np.ndarray, np.ndarray]):
    """A HIL scenario's plant as a Gymnasium environment (module docstring)."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (gymnasium's convention)

    def __init__(
        self,
        scenario: Any = "softtorque_kn",
        task: str = "stick_slip",
        *,
        overrides: Sequence[str] = (),
        episode_s: float | None = None,
        control_period_s: float | None = None,
        downhole: bool = False,
        reward_weights: Mapping[str, float] | None = None,
        reward_fn: Callable[[Any, np.ndarray, DrillStringEnv], float] | None = None,
        randomize: Mapping[str, tuple[float, float]] | None = None,
        controllers: Sequence[tuple[str, Mapping[str, Any]]] = (),
        record: bool = True,
        render_mode: str | None = None,
    ) -> None:
        from drillstring_sim.hil.inprocess import scenario_config

        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; tasks: {', '.join(TASKS)}")
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r}: this environment does not render")
        self.render_mode = None
        self.scenario = _scenario(scenario)
        self.task: Task = TASKS[task]
        self.overrides = tuple(overrides)
        self.downhole = bool(downhole)
        self.reward_fn = reward_fn
        weights = dict(self.task.weights)
        for key, value in (reward_weights or {}).items():
            if key not in weights:
                raise ValueError(
                    f"reward_weights: unknown weight {key!r}; {task}: {', '.join(weights)}"
                )
            weights[key] = float(value)
        self.reward_weights = weights
        self.randomize = {k: (float(lo), float(hi)) for k, (lo, hi) in (randomize or {}).items()}
        for key, (lo, hi) in self.randomize.items():
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"randomize: {key}: need finite low <= high, got {lo}, {hi}")
        self.controller_specs = [(name, dict(p)) for name, p in controllers]
        self.keep_record = bool(record)
        self._scenario_config = scenario_config
        self.cfg = scenario_config(self.scenario, self.overrides)
        self._build(self.cfg)
        period = float(self.sim.output_period_s)
        self.output_period_s = period
        cp = period if control_period_s is None else float(control_period_s)
        self.periods_per_step = round(cp / period)
        if self.periods_per_step < 1 or abs(self.periods_per_step * period - cp) > 1e-9:
            raise ValueError(
                f"control_period_s {cp!r} must be a whole number of output periods ({period} s)"
            )
        self.control_period_s = self.periods_per_step * period
        duration = self.scenario.duration_s if episode_s is None else float(episode_s)
        self.episode_periods = round(duration / period)
        if self.episode_periods < 1 + self.periods_per_step:
            raise ValueError(f"episode_s {duration!r} is shorter than two control periods")
        self.observation_names = tuple(self.task.observations) + (DOWNHOLE if self.downhole else ())
        self.action_names = self.task.actions
        low, high = self.task.action_bounds(self.cfg, self.sim.input_limits.range_abs)
        self.action_space = spaces.Box(np.array(low), np.array(high), dtype=np.float64)
        n = len(self.observation_names)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float64)
        self._done = True
        self._collector: Any = None
        self._previous = np.array(self.task.neutral_action(self.cfg))

    # the plant ----------------------------------------------------------------------------

    def _build(self, cfg: Any) -> None:
        from drillstring_sim.closedloop import ClosedLoop, reference_laws
        from drillstring_sim.model import Simulator

        laws = reference_laws(cfg, self.controller_specs)
        self.sim = Simulator(cfg)
        self._initial_state = self.sim.save_state()
        self.loop = ClosedLoop(self.sim, laws)
        clash = self.loop.commanded & set(self.task.actions)
        if clash:
            raise ValueError(f"controllers command {', '.join(sorted(clash))}: the agent's input")

    def _observe(self) -> np.ndarray:
        sample = self.loop.last
        assert sample is not None
        m, out = sample.measurements, sample.out
        values = [m[name] for name in self.task.observations]
        if self.downhole:
            values += [float(out.bit_speed_rad_s), float(out.wob_n)]
        return np.array(values, dtype=np.float64)

    def _info(self) -> dict[str, Any]:
        sample = self.loop.last
        assert sample is not None
        return {
            "t_s": sample.t_s,  # the sample time (the stamp, s): a control law's update time
            "stamp_ns": sample.stamp_ns,
            "periods": self.loop.periods,
            "measurements": dict(sample.measurements),
            "applied": dict(sample.applied),
            "command_rejections": self.loop.rejected_commands,
        }

    def _reward(self, out: Any, action: np.ndarray) -> float:
        if self.reward_fn is not None:
            return float(self.reward_fn(out, action, self))
        return self.task.reward(out, action, self._previous, self.cfg, self.reward_weights)

    def _period(self, action: np.ndarray) -> float:
        out = self.loop.step(dict(zip(self.action_names, action.tolist(), strict=True)))
        if self._collector is not None:  # with the commands as sent, as hil --in-process
            assert self.loop.last is not None
            self._collector.add(out, self.loop.last.applied)
        return self._reward(out, action)

    def check_action(self, action: Any) -> np.ndarray:
        """The action as a float64 array of the action space; ValueError (one line) for a
        wrong shape, a value that is not finite or one outside the space."""
        try:
            a = np.asarray(action, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"action {action!r} is not an array of numbers ({exc})") from None
        if a.shape != self.action_space.shape:
            raise ValueError(
                f"action {action!r}: expected shape {self.action_space.shape} "
                f"({', '.join(self.action_names)}), got {a.shape}"
            )
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action {a.tolist()} ({', '.join(self.action_names)}) is not finite")
        low, high = self.action_space.low, self.action_space.high
        if np.any(a < low) or np.any(a > high):
            raise ValueError(
                f"action {a.tolist()} ({', '.join(self.action_names)}) is outside the action "
                f"space [{low.tolist()}, {high.tolist()}]"
            )
        return a

    # the Gymnasium API ---------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"initial_action"}
        if unknown:
            raise ValueError(f"reset options: unknown {', '.join(sorted(unknown))}")
        if self.randomize:
            drawn = {
                k: float(self.np_random.uniform(lo, hi)) for k, (lo, hi) in self.randomize.items()
            }
            extra = [*self.overrides, *(f"{k}={v!r}" for k, v in drawn.items())]
            self.cfg = self._scenario_config(self.scenario, extra)
            self._build(self.cfg)
        else:
            self.sim.restore_state(self._initial_state)
        self.loop.start()
        if "initial_action" in options:
            first = self.check_action(options["initial_action"])
        else:
            first = np.array(self.task.neutral_action(self.cfg), dtype=np.float64)
        self._previous = first
        self._collector = None
        if self.keep_record:
            from drillstring_sim.analysis.loader import OutputCollector

            self._collector = OutputCollector(
                profile_every=max(1, round(0.1 / self.output_period_s))
            )
        self._done = False
        self.last_error = ""
        try:
            self._period(first)
        except Exception as exc:
            from drillstring_sim.model import SolverError

            if isinstance(exc, SolverError):
                self._done = True
                raise RuntimeError(f"the model failed in its first period: {exc}") from exc
            raise
        return self._observe(), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._done:
            raise EpisodeOver("the episode is over (or was never started): call reset()")
        a = self.check_action(action)
        from drillstring_sim.model import SolverError

        total = 0.0
        steps = 0
        terminated = False
        try:
            for _ in range(self.periods_per_step):
                total += self._period(a)
                steps += 1
                if self.loop.periods >= self.episode_periods:
                    break
        except SolverError as exc:
            terminated = True
            self.last_error = f"{type(exc).__name__}: {exc}".splitlines()[0]
        self._previous = a
        truncated = not terminated and self.loop.periods >= self.episode_periods
        self._done = terminated or truncated
        info = self._info()
        if terminated:
            info["error"] = self.last_error
        reward = total / steps if steps else 0.0
        return self._observe(), reward, terminated, truncated, info

    def close(self) -> None:
        self._done = True

    # after an episode ----------------------------------------------------------------------

    def record(self) -> Any:
        """The episode so far as an analysis Record (``record=True``)."""
        if self._collector is None:
            raise ValueError("no record: the environment was made with record=False")
        return self._collector.record({"source": "gymnasium"})

    def kpis(self, analysis_start_s: float | None = None) -> dict[str, Any]:
        """The KPIs of ``drillstring-sim hil`` of the episode so far, over ``[analysis_start_s
        (default the scenario's), end]``; ValueError when the episode has not reached it."""
        from drillstring_sim.hil.kpis import config_kpis

        start = self.scenario.analysis_start_s if analysis_start_s is None else analysis_start_s
        record = self.record()
        if not record.t_s[-1] > start:
            raise ValueError(
                f"the episode ends at {record.t_s[-1]:g} s, before the KPIs' window starts "
                f"({start:g} s): pass analysis_start_s"
            )
        return config_kpis(record, self.cfg, start)
