"""Timing and endurance tools: they measure the model and the node from outside.

A room of its own above everything it measures. It may import everything below it: the model,
the configuration, the runner (:func:`drillstring_sim.runner.simulate`), topics, bag/,
analysis/, sweep/ (its Dask machinery), validation/ (the metric values the accuracy bench
compares) and, of node/, only the layout of the messages it reads (:mod:`drillstring_sim.node.
state`); the node itself it starts as a subprocess, as a user would. Nothing in the package
imports bench/ but the ``drillstring-sim`` dispatcher (:mod:`drillstring_sim.cli`).

- :mod:`.cli`: the ``bench`` command (every option below); ``python -m drillstring_sim.bench``;
- :mod:`.model`: speed of the model and where the time of a step goes (the default);
- :mod:`.accuracy`: speed against accuracy over a grid of dt x element length (``--accuracy``);
- :mod:`.scaling`: cost against string length and element count, memory per DOF
  (``--scaling``);
- :mod:`.compare`: this model against another checkout's, in one run (``--compare TREE``);
- :mod:`.node`: the live node's jitter, CPU and latency (``--node``) and lockstep throughput
  (``--lockstep N``); :mod:`.startup`: its start-up time (``--startup``);
- :mod:`.soak`: the ``soak`` command, a long run of the node under load;
- :mod:`.common`: where the figures were measured, and the README blocks they write.
"""
