"""Exception types of the bag package."""

from __future__ import annotations


class BagError(Exception):
    """Base class of every error raised by :mod:`drillstring_sim.bag`."""


class BagWriteError(BagError):
    """A bag cannot be created or written (bad folder, topic, type, time or QoS)."""


class BagReadError(BagError):
    """A bag cannot be opened or read (missing files, no footer, unknown topic)."""


class BagCorruptError(BagReadError):
    """A bag's bytes fail their checks (chunk or summary CRC, damaged records)."""


class BagRepairError(BagError):
    """A bag cannot be repaired (nothing recoverable, no MCAP file)."""
