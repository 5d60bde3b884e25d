"""Hardware-in-the-loop bench: scenarios, node processes on a private domain, KPIs, report.

``drillstring-sim hil SCENARIO.yaml --out DIR`` (:mod:`.runner`); docs/controllers.md.

What the room may import: the configuration, analysis/ (records and metrics for the KPIs) and
bag/; the node and the controller nodes it starts as processes on a private DDS domain
(:mod:`.processes`), through their production entry points, never by importing them.
"""
