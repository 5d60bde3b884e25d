"""Gymnasium environments of the drill-string plant (``pip install 'drillstring_sim[gym]'``).

Importing this package registers the environments with Gymnasium::

    import gymnasium as gym
    import drillstring_sim.envs  # noqa: F401  (registers the ids)

    env = gym.make("drillstring_sim/StickSlip-v0")
    # or, without the import: gym.make("drillstring_sim.envs:drillstring_sim/StickSlip-v0")

=================================  ==============================================================
``drillstring_sim/StickSlip-v0``   the Kyllingstad & Nessjoen string of scenario
                                   ``softtorque_kn`` (50 m elements, 120 s): command the rotary
                                   speed from the top-drive speed and surface torque
``drillstring_sim/HeaveWOB-v0``    the Section 3.5 case with 1.5 m heave of scenario
                                   ``ahc_heave1_5`` (20 m elements, 120 s): command the active
                                   compensator force from the MRU, the stroke and the hook load
=================================  ==============================================================

Every keyword of :class:`~.drill_env.DrillStringEnv` can be given to ``gym.make`` (e.g.
``episode_s=30``, ``downhole=True``, ``overrides=["numerics.element_length_m=100"]``). The
environments wrap the in-process closed loop (:mod:`drillstring_sim.closedloop`) and add no
physics; the tasks, observations, actions and rewards are in :mod:`.tasks` and
docs/controllers.md ("Gymnasium").

What the room may import: closedloop, the model, control/, config/, analysis/ (the episode's
record) and hil/ (the scenarios and their KPIs); gymnasium and numpy.
"""

from __future__ import annotations

try:
    import gymnasium as gym
except ImportError as exc:  # pragma: no cover - the [gym] extra is not installed
    raise ImportError(
        "drillstring_sim.envs needs Gymnasium: pip install 'drillstring_sim[gym]'"
    ) from exc

from drillstring_sim.envs.drill_env import DrillStringEnv, EpisodeOver
from drillstring_sim.envs.tasks import DOWNHOLE, TASKS, Task

__all__ = ["DOWNHOLE", "ENV_IDS", "TASKS", "DrillStringEnv", "EpisodeOver", "Task"]

#: registered id -> the keywords of DrillStringEnv it stands for
ENV_IDS: dict[str, dict[str, str]] = {
    "drillstring_sim/StickSlip-v0": {"scenario": "softtorque_kn", "task": "stick_slip"},
    "drillstring_sim/HeaveWOB-v0": {"scenario": "ahc_heave1_5", "task": "heave_wob"},
}

for _id, _kwargs in ENV_IDS.items():
    if _id not in gym.registry:
        gym.register(
            id=_id,
            entry_point="drillstring_sim.envs.drill_env:DrillStringEnv",
            kwargs=dict(_kwargs),
            disable_env_checker=False,
        )
