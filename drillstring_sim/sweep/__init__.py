"""Parameter sweeps on Dask (``drillstring-sim sweep`` / ``sweep-report``); no ROS imports.

- :mod:`.spec`: the sweep file (base config, grid / zip / random axes), validated at load;
- :mod:`.case`: one case as a Dask task (the model, the runner's summary, the analysis metrics);
- :mod:`.cluster`: LocalCluster or a running scheduler, the workers' warm-up, the submit /
  as-finished loop (costliest case first);
- :mod:`.results`: per-case files and the results table (Parquet, CSV);
- :mod:`.run`: the sweep driver (resume, progress); :mod:`.report`: figures and summary;
- :mod:`.bench`: the speed-up benchmark (``--bench-workers``); :mod:`.cli`: the ``sweep`` command.
"""
