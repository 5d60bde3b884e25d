"""drillstring_sim: real-time ALT-coupled finite-element simulator of a riserless drill-string."""

__version__ = "0.1.0"
