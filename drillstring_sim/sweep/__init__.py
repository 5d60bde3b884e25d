"""Parameter sweeps on Dask (``drillstring-sim sweep`` / ``sweep-report``); no ROS imports.

The room may import the configuration, the model (its kernel cache, for the workers' warm-up),
the runner (the model run, :func:`drillstring_sim.runner.simulate`) and analysis/ (records,
metrics); nothing of validation/ or bench/, which use its Dask machinery (:mod:`.cluster`)
from above.

- :mod:`.spec`: the sweep file (base config, grid / zip / random axes), validated at load;
- :mod:`.case`: one case as a Dask task (the runner's model run and summary, the analysis
  metrics);
- :mod:`.cluster`: LocalCluster or a running scheduler, the workers' warm-up, the submit /
  as-finished loop (costliest case first);
- :mod:`.results`: per-case files and the results table (Parquet, CSV);
- :mod:`.run`: the sweep driver (resume, progress); :mod:`.report`: figures and summary;
- :mod:`.bench`: the speed-up benchmark (``--bench-workers``); :mod:`.cli`: the ``sweep`` command.
"""
