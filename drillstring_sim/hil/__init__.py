"""Hardware-in-the-loop bench: scenarios, node processes on a private domain, KPIs, report.

``drillstring-sim hil SCENARIO.yaml --out DIR`` (:mod:`.runner`), ``--in-process``
(:mod:`.inprocess`: the same runs through closedloop); both judged by :mod:`.results`;
docs/controllers.md.

What the room may import: the configuration, analysis/ (records and metrics for the KPIs),
bag/, control/ (the controller nodes' parameter tables, to check scenario files; the reference
laws), closedloop and model (``--in-process``: the laws on the model) and provenance (the
commit and date of the generated docs); the node and the controller nodes it
starts as processes on a private DDS domain
(:mod:`.processes`), through their production entry points, never by importing them.
"""
