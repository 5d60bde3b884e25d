"""Validation against the paper: claims, the Section 3 cases, the report, the sensitivity study.

The ``validate`` sub-command runs the paper's cases (config/cases/) as Dask tasks, evaluates the
paper's claims on their metrics and writes docs/validation.md. A layer above analysis/ (records,
metrics, figures), sweep/ (the Dask machinery, :mod:`drillstring_sim.sweep.cluster`) and the
runner (the model run, :func:`drillstring_sim.runner.simulate`), which it may import with the
configuration; nothing below imports it (only the accuracy bench, above, reads its values).

- :mod:`.claims`: the paper's claims as data, evaluated on the per-case metrics;
- :mod:`.cases`: one case file to its record and metrics, the cases as Dask tasks;
- :mod:`.report`: docs/validation.md (claims table, where we differ, cases, figures);
- :mod:`.sensitivity`: the choices the paper leaves open, moved one at a time;
- :mod:`.cli`: the ``validate`` command.
"""
