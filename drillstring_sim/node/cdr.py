"""A small CDR (XCDR1, little-endian) writer for the node's large messages (issue 11).

rclpy serialises a Python message field by field, converting every element of a sequence of
structs (``geometry_msgs/Point``, ``std_msgs/ColorRGBA``) from a Python object: for the string's
markers (two sequences of hundreds of elements) building the message and serialising it took
1.5-6 ms, several 1 kHz periods. :class:`CdrWriter` writes the same message from numpy arrays
(the marker array in about 0.2 ms; the padding bytes are zeros, where rclpy leaves whatever its
buffer held). It follows the rules rclpy's serialiser (Fast CDR, plain CDR as ROS 2
uses it) applies:

- the stream starts with the 4-byte encapsulation header ``00 01 00 00`` (CDR, little-endian);
  alignment counts from the byte after it;
- a primitive is aligned to its size (at most 8); a struct adds no padding of its own;
- a string is a uint32 length (with the NUL), its bytes and a NUL;
- a sequence is a uint32 count and its elements; the first element's alignment applies only
  when there is one (an empty sequence of doubles is not padded to 8).

Whoever builds a message with it checks it against ``rclpy.serialization.serialize_message``
(node/visual.py's :class:`~drillstring_sim.node.visual.MarkerEncoder` does at its first use,
and tests/test_visual.py on random content).
"""

from __future__ import annotations

import struct

import numpy as np

__all__ = ["CdrWriter"]

_HEADER = b"\x00\x01\x00\x00"
_I32 = struct.Struct("<i")
_U32 = struct.Struct("<I")


class CdrWriter:
    """Append CDR-encoded fields; :meth:`getvalue` gives the serialised message."""

    __slots__ = ("_n", "_parts")

    def __init__(self) -> None:
        self._parts: list[bytes] = [_HEADER]
        self._n = 0  # bytes after the encapsulation header

    def _align(self, size: int) -> None:
        pad = -self._n % size
        if pad:
            self._parts.append(b"\x00" * pad)
            self._n += pad

    def raw(self, data: bytes, align: int) -> None:
        """Bytes already encoded (little-endian), aligned to ``align`` first."""
        self._align(align)
        self._parts.append(data)
        self._n += len(data)

    def int32(self, value: int) -> None:
        self.raw(_I32.pack(value), 4)

    def uint32(self, value: int) -> None:
        self.raw(_U32.pack(value), 4)

    def boolean(self, value: bool) -> None:
        self._parts.append(b"\x01" if value else b"\x00")
        self._n += 1

    def float64s(self, values: np.ndarray | tuple[float, ...]) -> None:
        """Consecutive doubles (a struct of doubles: Point, Pose, Vector3)."""
        self.raw(np.asarray(values, dtype="<f8").tobytes(), 8)

    def float32s(self, values: np.ndarray | tuple[float, ...]) -> None:
        """Consecutive floats (ColorRGBA)."""
        self.raw(np.asarray(values, dtype="<f4").tobytes(), 4)

    def string(self, text: str) -> None:
        data = text.encode() + b"\x00"
        self.uint32(len(data))
        self._parts.append(data)
        self._n += len(data)

    def stamp(self, sec: int, nanosec: int) -> None:
        """builtin_interfaces/Time or Duration: int32 sec, uint32 nanosec."""
        self.raw(struct.pack("<iI", sec, nanosec), 4)

    def sequence(self, items: np.ndarray, item_align: int) -> None:
        """A sequence of fixed-size structs given as a contiguous array, one row per element
        (e.g. Point[]: an (n, 3) float64 array, ``item_align`` 8)."""
        n = len(items)
        self.uint32(n)
        if n:
            self.raw(np.ascontiguousarray(items).tobytes(), item_align)

    def empty_sequence(self) -> None:
        self.uint32(0)

    def getvalue(self) -> bytes:
        return b"".join(self._parts)
