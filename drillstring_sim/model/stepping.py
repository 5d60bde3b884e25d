"""An output period's time steps in one compiled call (issue 11: the per-step Python overhead).

``Simulator.advance`` ran every time step of an output period in Python: the input kinematics,
the step values, the prescribed top motion, the arguments of ``newton.attempt`` (43 of them,
3 us to enter compiled code), the Karnopp stick/slip decision of eq 45 and the acceptance; about
11 us of the 70 us step at 10 m elements. :func:`run_steps` does the same for a run of steps in
one call, in the same order and with the same operations, so the results are the same to the
bit (tests/test_model_speed.py). It returns to Python at the first step that needs more than
that: a matrix refresh due before it (``numerics.refresh_interval_s``, or after a slow step), or
a step whose attempt did not converge or left the top or bit non-finite. That step is then done
whole by the Python path (``Simulator._python_step``: the refresh at the accepted state, the
re-solve, the subdivision of issue 9), after :func:`run_steps` has put back what its attempts
changed that the Python path reads (the measured contraction rate, the benchmark's counts), so
that the Python path repeats the step exactly as before; the next call goes on from the step
after it.

:func:`input_kinematics` is the input path that both use (``Simulator._kin_at``): the planned
linear path of the controller inputs (inputs.py), else the embedded platform motion (eqs 40-41)
and rotary ramp.
"""

from __future__ import annotations

from . import integrator as it
from . import newton as nw
from ._jit import njit
from .bitrock import karnopp_switch
from .environment import drift_offset_jit, heave_motion_jit

# Inputs, in the order of inputs.INPUT_FIELDS (rows of ``kin``/``kin_mode``/``kin_par``).
IN_HEAVE, IN_DRIFT_X, IN_DRIFT_Y, IN_ROTARY, IN_FORCE = range(5)
N_IN = 5
# How an input moves over the period (``kin_mode``) and its parameters (``kin_par`` row):
KIN_PLAN = 0  # start + rate (t - t0): (start, rate, t0), inputs.PeriodPlan
KIN_HEAVE = 1  # eq 41: (amplitude, period, phase)
KIN_DRIFT = 2  # eq 40 times a direction factor: (mean, amplitude, period, phase, factor)
KIN_RAMP = 3  # rotary ramp to a constant speed: (speed, ramp time)
KIN_ZERO = 4
N_KIN_PAR = 5

# Float state in and out of run_steps (``fs``)
F_T, F_ANGLE, F_OM, F_DIR, F_PI, F_LAST_REFRESH = range(6)
# parameters (read only)
F_DT, F_REFRESH_INTERVAL, F_STICK_VEL, F_BIT_RADIUS, F_MU_STATIC = range(6, 11)
N_F = 11
# Integer state in and out (``ns``): the stick flag, slow steps (refresh before the next),
# time steps taken, swaps of the trial and accepted arrays in this call, and the period's
# accumulators (largest and summed Newton corrections per step, compensator end stop hit)
N_STICK, N_SLOW, N_STEP, N_SWAPS, N_IT_MAX, N_IT_SUM, N_HIT, N_PI_MODE = range(8)
N_N = 8

# A step with more corrections than this refreshes the matrix before the next one.
SLOW_STEP_CORRECTIONS = 6


@njit
def input_kinematics(t_s, kin_mode, kin_par, kin):
    """(value, rate, acceleration) of every input at ``t_s`` into the rows of ``kin``."""
    for f in range(kin_mode.shape[0]):
        mode = kin_mode[f]
        if mode == KIN_PLAN:
            rate = kin_par[f, 1]
            kin[f, 0] = kin_par[f, 0] + rate * (t_s - kin_par[f, 2])
            kin[f, 1] = rate
            kin[f, 2] = 0.0
        elif mode == KIN_HEAVE:
            h, dh, ddh = heave_motion_jit(t_s, kin_par[f, 0], kin_par[f, 1], kin_par[f, 2])
            kin[f, 0] = h
            kin[f, 1] = dh
            kin[f, 2] = ddh
        elif mode == KIN_DRIFT:
            s, ds, dds = drift_offset_jit(
                t_s, kin_par[f, 0], kin_par[f, 1], kin_par[f, 2], kin_par[f, 3]
            )
            c = kin_par[f, 4]
            kin[f, 0] = s * c
            kin[f, 1] = ds * c
            kin[f, 2] = dds * c
        elif mode == KIN_RAMP:
            speed = kin_par[f, 0]
            ramp = kin_par[f, 1]
            kin[f, 0] = speed * t_s / ramp if (ramp > 0.0 and t_s < ramp) else speed
            kin[f, 1] = 0.0
            kin[f, 2] = 0.0
        else:
            kin[f, 0] = 0.0
            kin[f, 1] = 0.0
            kin[f, 2] = 0.0


@njit
def prescribed_top(kin, top_angle, top_speed, top_acc, top):
    """The step's prescribed top motion into ``top`` (rows value, rate, acceleration; model
    frame y_model = -y_ros): platform drift, heave and rotary (newton.predict applies those of
    ``top_mask``)."""
    for r in range(3):
        top[r, nw.TOP_U] = kin[IN_DRIFT_X, r]
        top[r, nw.TOP_V] = -kin[IN_DRIFT_Y, r]
        top[r, nw.TOP_W] = -kin[IN_HEAVE, r]
    top[0, nw.TOP_TH] = top_angle
    top[1, nw.TOP_TH] = top_speed
    top[2, nw.TOP_TH] = top_acc


@njit
def step_values(s, t1, kin, pi_integral, stick, bit_dir):
    """The per-step values S of the residual (integrator.py) at the step end ``t1``."""
    s[it.S_T] = t1
    s[it.S_OMEGA_CMD] = kin[IN_ROTARY, 0]
    s[it.S_WPLAT] = -kin[IN_HEAVE, 0]
    s[it.S_WPLAT_DOT] = -kin[IN_HEAVE, 1]
    s[it.S_FACTIVE] = kin[IN_FORCE, 0]
    s[it.S_PI_INT] = pi_integral
    s[it.S_BIT_STICK] = 1.0 if stick else 0.0
    s[it.S_BIT_DIR] = bit_dir


@njit
def run_steps(
    k0,
    n_sub,
    d,
    v,
    a,
    d1,
    v1,
    a1,
    increment,
    increment1,
    damp_band,
    factor,
    stick_column,
    slip_sigma,
    c1,
    c2,
    max_it,
    kin_mode,
    kin_par,
    kin,
    fs,
    ns,
    fixed,
    top_dofs,
    top_mask,
    top,
    mass_band,
    c_rigid,
    elem,
    flags,
    gauss_s,
    gauss_w,
    grav,
    node,
    p,
    idx,
    s,
    r,
    diag,
    knode,
    delta,
    free,
    free_stick,
    tol,
    rho,
    react,
    counts,
    status,
):
    """Time steps ``k0`` .. ``n_sub - 1`` of an output period (the last one checked exactly),
    as ``Simulator._python_step`` does them when neither a refresh nor a fallback is needed;
    returns the index of the step the caller must do in Python (``n_sub``: none).

    The state is (d, v, a, increment) with ``fs``/``ns``; each accepted step swaps them with
    the trial arrays (d1, v1, a1, increment1) as the Python loop swaps its references, and
    counts the swaps in ``ns[N_SWAPS]`` (the caller swaps its references when it is odd).
    The arguments from ``kin_mode`` on are the same arrays for a simulator's life
    (``Simulator._loop_args``)."""
    dt = fs[F_DT]
    bth = idx[it.I_BIT_TH]
    counts[3] += 1
    for k in range(k0, n_sub):
        # Simulator._refresh_due: the matrix is refreshed by the Python path
        if fs[F_T] - fs[F_LAST_REFRESH] >= fs[F_REFRESH_INTERVAL] or ns[N_SLOW] > 0:
            return k
        t1 = fs[F_T] + dt
        input_kinematics(t1, kin_mode, kin_par, kin)
        om0 = fs[F_OM]
        om1 = kin[IN_ROTARY, 0]
        top_angle = fs[F_ANGLE] + 0.5 * dt * (om0 + om1)
        stick = ns[N_STICK] != 0
        bit_dir = fs[F_DIR]
        step_values(s, t1, kin, fs[F_PI], stick, bit_dir)
        prescribed_top(kin, top_angle, om1, (om1 - om0) / dt, top)
        exact_end = k == n_sub - 1
        # Simulator._solve_step: Karnopp stick/slip switching of eq 45
        rho0 = rho[0]
        c0, c1_count, c2_count = counts[0], counts[1], counts[2]
        total = 0
        solved_stick, solved_dir = stick, bit_dir
        decided = False
        failed = False
        for _attempt in range(4):
            s[it.S_BIT_STICK] = 1.0 if stick else 0.0
            s[it.S_BIT_DIR] = bit_dir
            free_dofs = free_stick if stick else free
            n_it = nw.attempt(
                d, v, a, dt, increment, fixed, top_dofs, top_mask, top, stick, d1, v1, a1,
                mass_band, damp_band, c_rigid, elem, flags, gauss_s, gauss_w, grav, node, p,
                idx, s, r, diag, knode, factor, delta, stick_column, slip_sigma,
                free_dofs, c1, c2, tol, max_it, exact_end, rho, react,
                counts, increment1, status,
            )  # fmt: skip
            if n_it < 0:
                failed = True
                break
            total += n_it
            solved_stick, solved_dir = stick, bit_dir
            # react[2]: the torque the rock must supply to hold the bit
            decided, stick, bit_dir = karnopp_switch(
                stick, bit_dir, v1[bth], react[2], diag[it.D_WOB], fs[F_BIT_RADIUS],
                fs[F_MU_STATIC], fs[F_STICK_VEL],
            )  # fmt: skip
            if decided:
                break
        if failed or status[0] == 0.0:
            # the Python path refreshes at the state, re-solves, subdivides: it repeats the
            # step from what it read before this one (the trial arrays are scratch)
            rho[0] = rho0
            counts[0], counts[1], counts[2] = c0, c1_count, c2_count
            return k
        if not decided:
            # both rejected four times: the state solved last, with its flags
            stick, bit_dir = solved_stick, solved_dir
        if total > SLOW_STEP_CORRECTIONS:
            ns[N_SLOW] += 1
        if total > ns[N_IT_MAX]:
            ns[N_IT_MAX] = total
        ns[N_IT_SUM] += total
        # accept: the trial arrays become the state
        increment, increment1 = increment1, increment
        d, d1 = d1, d
        v, v1 = v1, v
        a, a1 = a1, a
        ns[N_SWAPS] += 1
        fs[F_T] = t1
        ns[N_STEP] += 1
        fs[F_ANGLE] = top_angle
        fs[F_OM] = om1
        ns[N_STICK] = 1 if stick else 0
        fs[F_DIR] = bit_dir
        if ns[N_PI_MODE] != 0:
            fs[F_PI] = diag[it.D_PI_INT]
        if diag[it.D_HIT] != 0.0:
            ns[N_HIT] = 1
    return n_sub
