"""Finite-element mesh of the string: nodes, elements and their section properties.

MODEL_NOTES.md §1: z points down from the rig floor (taken at sea level); the string is a list of
segments from top to bottom; nodes are placed at every segment boundary and at the mudline so that
each element lies wholly in one segment and in one zone (seawater or hole). Node DOFs follow eq 27:
(u, u', v, v', w, theta_z), six per node, numbered node by node (half-bandwidth 11).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

DOF_PER_NODE = 6
U, DU, V, DV, W, TH = range(DOF_PER_NODE)


@dataclass(frozen=True)
class Section:
    """Annular section of one segment (eq 24: I = pi(D^4-d^4)/64, I_p = 2I)."""

    od_m: float
    id_m: float
    density_kg_m3: float
    youngs_modulus_pa: float
    shear_modulus_pa: float

    @property
    def area_m2(self) -> float:
        return math.pi / 4.0 * (self.od_m**2 - self.id_m**2)

    @property
    def outer_area_m2(self) -> float:
        return math.pi / 4.0 * self.od_m**2

    @property
    def inner_area_m2(self) -> float:
        return math.pi / 4.0 * self.id_m**2

    @property
    def inertia_m4(self) -> float:
        return math.pi / 64.0 * (self.od_m**4 - self.id_m**4)

    @property
    def wall_m(self) -> float:
        return 0.5 * (self.od_m - self.id_m)


@dataclass(frozen=True)
class Mesh:
    """Nodes and elements of the string with per-element section data.

    Arrays are indexed by element (``elem_*``) or node (``node_*``).
    """

    node_z_m: np.ndarray
    elem_length_m: np.ndarray
    elem_segment: np.ndarray  # index of the segment an element belongs to
    elem_in_sea: np.ndarray  # bool: element above the mudline
    sections: tuple[Section, ...]
    mudline_node: int
    water_depth_m: float

    @property
    def n_nodes(self) -> int:
        return int(self.node_z_m.size)

    @property
    def n_elements(self) -> int:
        return int(self.elem_length_m.size)

    @property
    def n_dofs(self) -> int:
        return DOF_PER_NODE * self.n_nodes

    @property
    def bit_node(self) -> int:
        return self.n_nodes - 1

    def dof(self, node: int, kind: int) -> int:
        """Global index of DOF ``kind`` (U, DU, V, DV, W, TH) of ``node``."""
        return DOF_PER_NODE * node + kind

    def node_at_depth(self, z_m: float) -> int:
        """Node nearest to depth ``z_m`` below the rig floor."""
        return int(np.argmin(np.abs(self.node_z_m - z_m)))

    def elem_values(self, attr: str) -> np.ndarray:
        """Per-element array of a Section attribute, e.g. ``elem_values('od_m')``."""
        per_segment = np.array([getattr(s, attr) for s in self.sections])
        return per_segment[self.elem_segment]


def build_mesh(
    segment_lengths_m: list[float],
    sections: list[Section],
    water_depth_m: float,
    element_length_m: float,
) -> Mesh:
    """Split every segment (and the segment holding the mudline, at the mudline) into equal
    elements no longer than ``element_length_m``."""
    if len(segment_lengths_m) != len(sections):
        raise ValueError("one section per segment is required")
    bounds = np.concatenate([[0.0], np.cumsum(segment_lengths_m)])
    if not 0.0 < water_depth_m < bounds[-1]:
        raise ValueError(
            f"water depth {water_depth_m} m must lie inside the string (0, {bounds[-1]}) m"
        )
    breaks = np.unique(np.concatenate([bounds, [water_depth_m]]))
    z_nodes = [0.0]
    elem_len: list[float] = []
    elem_seg: list[int] = []
    for z0, z1 in itertools.pairwise(breaks):
        span = z1 - z0
        n = max(1, math.ceil(span / element_length_m - 1e-9))
        seg = int(np.searchsorted(bounds, 0.5 * (z0 + z1)) - 1)
        for k in range(n):
            z_nodes.append(z0 + span * (k + 1) / n)
            elem_len.append(span / n)
            elem_seg.append(seg)
    node_z = np.array(z_nodes)
    node_z[-1] = bounds[-1]
    mud = int(np.argmin(np.abs(node_z - water_depth_m)))
    lengths = np.diff(node_z)
    mid = 0.5 * (node_z[:-1] + node_z[1:])
    return Mesh(
        node_z_m=node_z,
        elem_length_m=lengths,
        elem_segment=np.array(elem_seg, dtype=np.int64),
        elem_in_sea=mid < water_depth_m,
        sections=tuple(sections),
        mudline_node=mud,
        water_depth_m=float(water_depth_m),
    )
