"""The model's envelope in physical words (issue 25): what the string is doing that takes it
towards or beyond what the model can follow, and what the user can do about it.

:func:`diagnose` reads a state (displacements, velocities, the last residual's diagnostics, the
applied inputs) and ranks what it finds by how far each quantity is beyond its limit:

* compression beyond a section's buckling load (damping.compression_limits: Lubinski 1950 in
  the sea, Dawson & Paslay 1984 in the hole);
* the weight on bit against its static value W_b0 (Table 6);
* a negative top tension: the rig pushing the string down, which a hook cannot do;
* the compensator stroke beyond its end stops (compensator.stroke_limits_m), and its speed;
* lateral speeds of the string in the hole (whirl, slamming on the wall);
* the departure angle of the string below the top beyond the moderate rotations of the
  formulation (eq 12, small slopes; the Green membrane strain of docs/model.md holds to
  ~0.3 rad);
* the applied inputs against their documented ranges (config ``inputs``).

The SolverError of a step that cannot be solved carries the text (``physical``) and the advice
(``advice``: restore, reset, and which input to change); the node's ERROR line and /diagnostics
say both (issue 25 "a plain-words stop").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import integrator as it
from .element import GAUSS_S, GAUSS_W, element_axial_force
from .inputs import INPUT_FIELDS, UNITS, InputLimits
from .mesh import DOF_PER_NODE, DU, DV, U, V

# A departure angle beyond this (rad) is past the moderate rotations the element formulation
# is verified for (docs/model.md "Large slopes at the top": the Green membrane strain keeps the
# lateral tension positive to 0.6 rad in tests/test_model_element.py; eq 12 takes tan ~ angle).
SLOPE_LIMIT_RAD = 0.3
# Lateral speed (m/s) in the hole beyond which the string slams across its clearance within a
# few steps (the fuzz failures of issue 25 showed 8-35 m/s before the mends).
HOLE_SPEED_LIMIT_M_S = 5.0


@dataclass(frozen=True)
class Finding:
    """One quantity beyond (``ratio`` > 1) or towards (< 1) its limit, in words."""

    ratio: float
    text: str
    advice: str = ""


def _segment_name(system, e: int) -> str:
    return system.cfg.string.segments[int(system.mesh.elem_segment[e])].name


def diagnose(
    system, damping, st, work, react: np.ndarray, hook_load_n: float, limits: InputLimits
) -> list[Finding]:
    """The findings of the state ``st`` (the simulator's _State) with the last residual's
    diagnostics in ``work["diag"]`` and reactions ``react`` (top w, top theta, bit theta),
    the static hook load, most severe first."""
    cfg = system.cfg
    mesh = system.mesh
    d, v = st.d, st.v
    diag = work["diag"]
    out: list[Finding] = []
    # compression past buckling
    limit = damping.compression_limit_n
    worst, worst_e, worst_n = 0.0, -1, 0.0
    xi = float(system.flags[0])
    for e in range(mesh.n_elements):
        n_ax = element_axial_force(d, e, system.elem, xi, GAUSS_S, GAUSS_W)
        if n_ax < 0.0 and -n_ax / limit[e] > worst:
            worst, worst_e, worst_n = -n_ax / limit[e], e, n_ax
    if worst_e >= 0 and worst > 0.5:
        z = 0.5 * (mesh.node_z_m[worst_e] + mesh.node_z_m[worst_e + 1])
        where = "in the sea" if mesh.elem_in_sea[worst_e] else "in the hole"
        out.append(
            Finding(
                worst,
                f"the {_segment_name(system, worst_e)} at {z:.0f} m {where} is compressed with "
                f"{-worst_n / 1e3:.0f} kN, {worst:.3g} x its buckling load of "
                f"{limit[worst_e] / 1e3:.3g} kN",
                "lower what presses the string down (heave down without the compensator, a "
                "negative active compensator force, a fast drop onto bottom)",
            )
        )
    # weight on bit
    wob = float(diag[it.D_WOB])
    w0 = float(cfg.bit_rock.wob_static_n)
    if w0 > 0.0 and wob > 2.0 * w0:
        out.append(
            Finding(
                wob / (10.0 * w0),
                f"WOB {wob / 1e6:.3g} MN, {wob / w0:.3g} x the static {w0 / 1e3:.0f} kN: the "
                "bit is pressed into the rock (a landing on bottom or the rig pushing down)",
                "lift off or slow the descent before the bit lands",
            )
        )
    # top tension
    comp = cfg.compensator.enabled
    top = float(diag[it.D_FCOMP]) if comp else -float(react[0])
    if top < 0.0:
        out.append(
            Finding(
                1.0 + (-top / max(hook_load_n, 1.0)),
                f"the top is pushed down with {-top / 1e3:.0f} kN (a hook cannot push: the "
                "string is compressed from the rig floor)",
                "keep the top in tension: less heave down"
                + ("" if comp else " without the compensator, or enable it"),
            )
        )
    # compensator stroke and end stops
    if comp:
        stroke = float(d[system.top_w] - work["s"][it.S_WPLAT])
        rate = float(v[system.top_w] - work["s"][it.S_WPLAT_DOT])
        stops = cfg.compensator.stroke_limits_m
        if stops is not None:
            lo, hi = stops
            past = stroke - hi if stroke > hi else (lo - stroke if stroke < lo else 0.0)
            if past > 0.0:
                out.append(
                    Finding(
                        1.0 + past / 0.1,
                        f"the compensator is {past:.3g} m into its end stop (stroke "
                        f"{stroke:.3g} m, moving at {rate:.3g} m/s)",
                        "keep the stroke within its range: a smaller active force, less heave",
                    )
                )
    # lateral speed in the hole
    hole = np.nonzero(~mesh.elem_in_sea)[0]
    if hole.size:
        nodes = np.unique(np.concatenate([hole, hole + 1]))
        vel = v.reshape(-1, DOF_PER_NODE)
        speeds = np.hypot(vel[nodes, U], vel[nodes, V])
        j = int(np.argmax(speeds))
        if speeds[j] > 0.5 * HOLE_SPEED_LIMIT_M_S:
            out.append(
                Finding(
                    speeds[j] / HOLE_SPEED_LIMIT_M_S,
                    f"the string at {mesh.node_z_m[nodes[j]]:.0f} m in the hole moves sideways "
                    f"at {speeds[j]:.3g} m/s (whirl, slamming on the wall)",
                    "lower the rotary speed or the WOB",
                )
            )
    # departure angle
    nodes_d = d.reshape(-1, DOF_PER_NODE)
    slope = np.hypot(nodes_d[:, DU], nodes_d[:, DV])
    j = int(np.argmax(slope))
    if slope[j] > 0.5 * SLOPE_LIMIT_RAD:
        out.append(
            Finding(
                slope[j] / SLOPE_LIMIT_RAD,
                f"the string at {mesh.node_z_m[j]:.0f} m leans {slope[j]:.3g} rad "
                f"({math.degrees(slope[j]):.0f} deg), against the {SLOPE_LIMIT_RAD:g} rad of "
                "moderate rotations the model is made for",
                "move the vessel back over the well, more slowly",
            )
        )
    # inputs against their ranges
    sh = st.shaper
    for name in INPUT_FIELDS:
        rng = limits.range_abs[name]
        val = float(sh.value[name])
        if rng > 0.0 and abs(val) > 0.8 * rng:
            out.append(
                Finding(
                    abs(val) / rng,
                    f"input {name} = {val:.4g} {UNITS[name]} ({100.0 * abs(val) / rng:.0f} % "
                    "of its range)",
                    f"bring {name} back from its limit",
                )
            )
    out.sort(key=lambda f: -f.ratio)
    return out


def at_state(
    system, damping, st, work, mass_band, c_rigid, p, idx, hook_load_n: float, limits
) -> list[Finding]:
    """``diagnose`` at the simulator's accepted state ``st``, from a residual evaluated there
    into scratch copies of the work arrays ``work`` (the stepping path's are left alone)."""
    scratch = {
        "r": np.zeros_like(work["r"]),
        "diag": work["diag"].copy(),
        "knode": work["knode"].copy(),
        "s": work["s"].copy(),
    }
    it.residual(
        st.d, st.v, st.a, mass_band, st.damp_band, c_rigid, system.elem, system.flags,
        GAUSS_S, GAUSS_W, system.gravity_load_n, system.node, p, idx,
        scratch["s"], scratch["r"], scratch["diag"], scratch["knode"],
    )  # fmt: skip
    react = np.array([scratch["r"][system.top_w], scratch["r"][system.top_th], 0.0])
    return diagnose(system, damping, st, scratch, react, hook_load_n, limits)


def buckling_warning(system, damping, worst: np.ndarray, t_s: float) -> str:
    """The once-a-run warning of the first Newton-matrix refresh that finds an element
    compressed past its section's buckling load (``worst``: the element and the multiple of
    its load, element.compressed_tension_stiffening): which section, where, how much, and what
    the model does about it (docs/model.md items 15-16)."""
    e = int(worst[0])
    mesh = system.mesh
    z = 0.5 * (mesh.node_z_m[e] + mesh.node_z_m[e + 1])
    limit = float(damping.compression_limit_n[e])
    where = "in the sea" if mesh.elem_in_sea[e] else "in the hole"
    return (
        f"the {_segment_name(system, e)} at {z:.0f} m depth {where} is compressed with "
        f"{worst[1] * limit / 1e3:.0f} kN at t = {t_s:.3f} s, {worst[1]:.3g} x its buckling "
        f"load of {limit / 1e3:.3g} kN: it buckles there (a helix against the wall in the "
        "hole, loops in the sea); the model damps it as unstressed and holds it within the "
        "hole, but does not resolve a helix shorter than two elements "
        "(numerics.element_length_m) and knows no yield: its lateral outputs there are "
        "indicative (docs/model.md, 'Compressed past buckling')"
    )


def words(findings: list[Finding], n: int = 3) -> tuple[str, str]:
    """(what physically happened, what the user can do) from the ``n`` most severe findings."""
    top = findings[:n]
    what = (
        "; ".join(f.text for f in top)
        if top
        else "no monitored quantity near its limit (compression, WOB, top tension, stroke, "
        "lateral speed in the hole, departure angle, inputs)"
    )
    todo = ["restore the last snapshot (~/restore) or reset (~/reset)"]
    seen: set[str] = set()
    for f in top:
        if f.advice and f.advice not in seen:
            seen.add(f.advice)
            todo.append(f.advice)
    return what, "; ".join(todo)
