"""Speed of the coupled model (``drillstring-sim bench``; the command is :mod:`.cli`).

The model benchmark runs the Table 4-6 string with every effect on (two-way coupling, wall
contact, sea loads, stick-slip, heave compensator), after a warm-up (JIT compilation, first
refreshes), and prints DOFs, steps per second, the real-time factor (simulated seconds per wall
second) and where the time of one step goes.
"""

from __future__ import annotations

import time
import timeit
from typing import Any

import numpy as np


def _kernel_profile(sim) -> dict[str, float]:
    """Median CPU cost (us) of the pieces of one time step at the current state: the residual
    (internal force part named), one Newton correction (banded solve + Newmark update), one
    matrix refresh, and the stepping overhead: the Python of a period with the compiled
    stepping loop replaced by a no-op (plan, input path, outputs; per step), the cost of
    entering that loop (stepping.run_steps: arguments in and out), and per step attempt what
    the loop does besides the residual and the corrections (input kinematics, step values,
    the predictor; an attempt bounded to no iteration). Each piece is timed alone, in a loop
    that keeps its data in cache; ``newton_pair_us`` times a residual and a correction in turns,
    as a step runs them, which costs more than the two alone once their arrays no longer fit
    in the core's cache together (``breakdown_interplay_us``). The state is restored
    afterwards."""
    from drillstring_sim.model import integrator as it
    from drillstring_sim.model import newton as nw
    from drillstring_sim.model.banded import band_solve
    from drillstring_sim.model.element import GAUSS_S, GAUSS_W, internal_force

    sy, st, w = sim.system, sim._st, sim._work
    args = (
        st.d,
        st.v,
        st.a,
        sim._mass_m,  # the form the step multiplies (banded.mass_diagonals)
        st.damp_band,
        sim._c_rigid,
        sy.elem,
        sy.flags,
        GAUSS_S,
        GAUSS_W,
        sy.gravity_load_n,
        sy.node,
        sim._p,
        sim._idx,
        w["s"].copy(),
        w["r"].copy(),
        w["diag"].copy(),
        w["knode"].copy(),
    )
    n = sy.n_dofs
    f = np.zeros(n)
    x = np.zeros(n)
    r = w["r"].copy()
    d, v, a = st.d.copy(), st.v.copy(), st.a.copy()

    def med(fn, number: int) -> float:
        # CPU time of this process: on a shared machine, wall time counts the other loads too
        reps = timeit.repeat(fn, number=number, repeat=5, timer=time.process_time)
        return 1e6 * float(np.median(reps)) / number

    def correction() -> None:
        nw.correct(
            st.factor, r, x, st.stick_column, -1, sy.bit_th, st.slip_sigma, d, v, a, 1.0, 1.0
        )

    saved = sim.save_state()
    counts = sim.newton_counts.copy()

    def newton_pair() -> None:
        it.residual(*args)
        correction()

    out = {
        "residual_us": med(lambda: it.residual(*args), 300),
        "internal_force_us": med(
            lambda: internal_force(st.d, sy.elem, sy.flags, GAUSS_S, GAUSS_W, f), 300
        ),
        "banded_solve_us": med(lambda: band_solve(st.factor, f, x), 300),
        "correction_us": med(correction, 300),
        "refresh_us": med(lambda: sim._refresh(st.d, st.v), 10),
    }
    # the pair less its two pieces, timed in turns (a difference of timings: drift cancels)
    pair, extra = [], []
    for _ in range(9):
        t_res, t_cor, t_pair = (
            timeit.timeit(fn, number=100, timer=time.process_time) / 100
            for fn in (lambda: it.residual(*args), correction, newton_pair)
        )
        pair.append(t_pair)
        extra.append(t_pair - t_res - t_cor)
    out["newton_pair_us"] = 1e6 * float(np.median(pair))
    out["newton_pair_extra_us"] = 1e6 * float(np.median(extra))
    sim.restore_state(saved)
    n_sub = sim.steps_per_output
    # entering the compiled loop past its last step: arguments in and out only
    out["loop_call_us"] = med(lambda: sim._run_steps(n_sub), 300)

    # one step's attempt bounded to no iteration (max_it = -1: the loop hands the step back
    # right after the predictor), refresh not due; minus the entry
    def bounded_step() -> None:
        now = sim._st  # restore_state replaces it
        now.last_refresh_t_s, now.slow_steps = now.t_s, 0
        sim._run_steps(0, max_it=-1)

    out["newton_call_us"] = max(0.0, med(bounded_step, 300) - out["loop_call_us"])
    sim.restore_state(saved)
    sim._run_steps = lambda k0, max_it=None: n_sub  # shadows the method: no steps
    try:
        n_periods = 20
        out["python_step_us"] = med(sim.advance, n_periods) / n_sub
    finally:
        del sim._run_steps
        sim.restore_state(saved)
        sim.newton_counts[:] = counts
    return out


def _breakdown(res: dict[str, Any], dt_s: float) -> dict[str, float]:
    """Where the measured step time goes: each piece's cost times how often a step runs it, as
    a fraction of the step's CPU time (``breakdown_accounted_fraction``; the pieces are timed in
    CPU time) and of its wall time (the same on a quiet machine). ``interplay``: what the
    residual and the correction cost more in turns than alone (cache), per correction."""
    parts = {
        "residual": res["residual_us"] * res["residuals_per_step"],
        "correction": res["correction_us"] * res["newton_corrections_per_step"],
        "refresh": res["refresh_us"] * res["refreshes_per_s"] * dt_s,
        "python": res["python_step_us"]
        + res["loop_call_us"] * res["loop_calls_per_step"]
        + res["newton_call_us"] * res["newton_calls_per_step"],
        "interplay": max(0.0, res["newton_pair_extra_us"]) * res["newton_corrections_per_step"],
    }
    out = {f"breakdown_{k}_us": v for k, v in parts.items()}
    out["breakdown_accounted_fraction"] = sum(parts.values()) / res["step_cpu_us"]
    out["breakdown_accounted_fraction_wall"] = sum(parts.values()) / res["step_us"]
    return out


def run_model_benchmark(
    element_length_m: float,
    dt_s: float,
    duration_s: float,
    warmup_s: float = 1.0,
    overrides: tuple[str, ...] = (),
) -> dict[str, Any]:
    """Time ``duration_s`` of simulated time at one mesh size; returns the figures."""
    from drillstring_sim.config import load_config
    from drillstring_sim.model import Simulator

    cfg = load_config(
        None,
        [
            f"numerics.element_length_m={element_length_m}",
            f"numerics.dt_s={dt_s}",
            f"numerics.output_period_s={max(dt_s, round(0.01 / dt_s) * dt_s)}",
            *overrides,
        ],
    )
    t0 = time.perf_counter()
    sim = Simulator(cfg)
    setup_s = time.perf_counter() - t0
    n_out = max(1, round(warmup_s / sim.output_period_s))
    for _ in range(n_out):
        sim.advance()
    n_out = max(1, round(duration_s / sim.output_period_s))
    iters = 0
    refreshes0 = sim._st.refreshes
    counts0 = sim.newton_counts.copy()
    t0 = time.perf_counter()
    cpu0 = time.process_time()
    stick_steps = 0
    for _ in range(n_out):
        out = sim.advance()
        iters += out.newton_iterations_mean * out.steps
        stick_steps += out.stick
    wall = time.perf_counter() - t0
    cpu = time.process_time() - cpu0
    steps = n_out * sim.steps_per_output
    sim_s = n_out * sim.output_period_s
    calls, residuals, _, loops = (sim.newton_counts - counts0).tolist()
    res = {
        "dofs": sim.info.dofs,
        "elements": sim.info.n_elements,
        "element_length_m": element_length_m,
        "dt_s": sim.dt_s,
        "simulated_s": sim_s,
        "wall_s": wall,
        "cpu_s": cpu,
        "setup_s": setup_s,
        "steps_per_s": steps / wall,
        "real_time_factor": sim_s / wall,
        "step_us": 1e6 * wall / steps,
        "step_cpu_us": 1e6 * cpu / steps,
        "step_us_per_element": 1e6 * wall / steps / sim.info.n_elements,
        "newton_corrections_per_step": iters / steps,
        "residuals_per_step": residuals / steps,
        "newton_calls_per_step": calls / steps,
        "loop_calls_per_step": loops / steps,
        "refreshes_per_s": (sim._st.refreshes - refreshes0) / sim_s,
        "stick_fraction": stick_steps / n_out,
        "backend": sim.info.backend,
    }
    res.update(_kernel_profile(sim))
    res.update(_breakdown(res, sim.dt_s))
    return res


def print_table(rows: list[dict[str, Any]]) -> None:
    """Print the rows of :func:`run_model_benchmark` as a table (``drillstring-sim bench``)."""
    cols = [
        ("dofs", "DOFs", "{:d}"),
        ("element_length_m", "elem m", "{:.1f}"),
        ("dt_s", "dt s", "{:.4f}"),
        ("steps_per_s", "steps/s", "{:.0f}"),
        ("real_time_factor", "RTF", "{:.2f}"),
        ("step_us", "us/step", "{:.1f}"),
        ("step_us_per_element", "us/step/elem", "{:.3f}"),
        ("newton_corrections_per_step", "corr/step", "{:.2f}"),
        ("residuals_per_step", "res/step", "{:.2f}"),
        ("residual_us", "residual us", "{:.1f}"),
        ("banded_solve_us", "solve us", "{:.1f}"),
        ("correction_us", "corr us", "{:.1f}"),
        ("refresh_us", "refresh us", "{:.0f}"),
        ("refreshes_per_s", "refresh/s", "{:.1f}"),
        ("python_step_us", "python us", "{:.1f}"),
        ("breakdown_interplay_us", "cache us", "{:.1f}"),
        ("breakdown_accounted_fraction", "accounted", "{:.2f}"),
    ]
    print("  ".join(h for _, h, _ in cols))
    for r in rows:
        print("  ".join(f.format(r[k]).rjust(len(h)) for k, h, f in cols))
