"""Hardware-in-the-loop bench: scenarios, node processes on a private domain, KPIs, report.

``drillstring-sim hil SCENARIO.yaml --out DIR`` (:mod:`.runner`); docs/controllers.md.
"""
