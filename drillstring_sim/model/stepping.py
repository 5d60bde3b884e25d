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

Drilling (issue 19): the drawworks moves the block one time step at a time
(drawworks.block_step, when ``F_DW_ON``), into the input row ``IN_BLOCK`` (the block travel
from its static height, up positive, which the top and the compensator frame follow); after
each accepted step the rock surface advances by the cutting law (bitrock.cut_step, when
``F_PEN_ON``) and the period's cut, rotation, work and WOB integral are summed in ``fs``. Both
are skipped when off, so that the paper's fixed top and fixed rock keep their bits.
"""

from __future__ import annotations

from . import integrator as it
from . import newton as nw
from ._jit import njit
from .bitrock import cut_step, karnopp_switch
from .drawworks import AT_NO_END, block_step
from .environment import drift_offset_jit, heave_motion_jit

# Inputs, in the order of inputs.INPUT_FIELDS (rows of ``kin``/``kin_mode``/``kin_par``), then
# the block travel of the drawworks (``block_kinematics``; its mode stays KIN_ZERO).
IN_HEAVE, IN_DRIFT_X, IN_DRIFT_Y, IN_ROTARY, IN_FORCE, IN_BLOCK = range(6)
N_IN = 6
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
# Drilling state in and out (the hole drilled since the start, block height, velocity and the
# period's velocity command), the period's sums (written by both paths, reset by the caller:
# depth cut, forward bit rotation, rotary work, integral of the WOB over time), and parameters
# (penetration and drawworks on, 1 / (2 pi a S), W_f, the drive's limits, the travel range, the
# block's static height).
F_DRILLED, F_BLK_X, F_BLK_V, F_BLK_CMD = range(11, 15)
F_CUT, F_CUT_ANGLE, F_BIT_WORK, F_WOB_INT = range(15, 19)
(
    F_PEN_ON,
    F_ROP_GAIN,
    F_CONTACT_WOB,
    F_DW_ON,
    F_BLK_VMAX,
    F_BLK_AMAX,
    F_BLK_LO,
    F_BLK_HI,
    F_BLK_X0,
) = range(19, 28)
N_F = 28
# Integer state in and out (``ns``): the stick flag, slow steps (refresh before the next),
# time steps taken, swaps of the trial and accepted arrays in this call, and the period's
# accumulators (largest and summed Newton corrections per step, compensator end stop hit)
# and the period's block end stop (drawworks.AT_* of the last step that met one)
N_STICK, N_SLOW, N_STEP, N_SWAPS, N_IT_MAX, N_IT_SUM, N_HIT, N_PI_MODE, N_BLK_HIT = range(9)
N_N = 9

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
    frame y_model = -y_ros): platform drift, heave plus block travel (a top without a
    compensator) and rotary (newton.predict applies those of ``top_mask``)."""
    for r in range(3):
        top[r, nw.TOP_U] = kin[IN_DRIFT_X, r]
        top[r, nw.TOP_V] = -kin[IN_DRIFT_Y, r]
        # the top hangs from the block: heave and block travel, both up positive (the block
        # row is +0.0 without a drawworks, and x - 0.0 is x to the bit)
        top[r, nw.TOP_W] = -kin[IN_HEAVE, r] - kin[IN_BLOCK, r]
    top[0, nw.TOP_TH] = top_angle
    top[1, nw.TOP_TH] = top_speed
    top[2, nw.TOP_TH] = top_acc


@njit
def step_values(s, t1, kin, pi_integral, stick, bit_dir, drilled):
    """The per-step values S of the residual (integrator.py) at the step end ``t1``: the
    compensator frame (platform plus block travel, z down) and the rock surface of the step
    (``drilled``: the hole deepened since the start)."""
    s[it.S_T] = t1
    s[it.S_OMEGA_CMD] = kin[IN_ROTARY, 0]
    s[it.S_WPLAT] = -kin[IN_HEAVE, 0] - kin[IN_BLOCK, 0]
    s[it.S_WPLAT_DOT] = -kin[IN_HEAVE, 1] - kin[IN_BLOCK, 1]
    s[it.S_FACTIVE] = kin[IN_FORCE, 0]
    s[it.S_PI_INT] = pi_integral
    s[it.S_BIT_STICK] = 1.0 if stick else 0.0
    s[it.S_BIT_DIR] = bit_dir
    s[it.S_DRILLED] = drilled


@njit
def block_kinematics(fs, kin):
    """The block's time step (drawworks.block_step from ``fs``'s height, velocity and
    command) into the input row IN_BLOCK (travel from the static height, its rate and
    acceleration); returns (x1, v1, hit) for the caller to keep when it accepts the step."""
    x1, v1, acc, hit = block_step(
        fs[F_BLK_X], fs[F_BLK_V], fs[F_BLK_CMD], fs[F_DT], fs[F_BLK_VMAX], fs[F_BLK_AMAX],
        fs[F_BLK_LO], fs[F_BLK_HI],
    )  # fmt: skip
    kin[IN_BLOCK, 0] = x1 - fs[F_BLK_X0]
    kin[IN_BLOCK, 1] = v1
    kin[IN_BLOCK, 2] = acc
    return x1, v1, hit


def python_block_step(fs, kin, x0: float, v0: float, command: float) -> tuple:
    """:func:`block_kinematics` from the Python path's state (Simulator._python_step):
    (x0, v0, acceleration, x1, v1, hit), the step that path keeps until it accepts it and
    whose constant-acceleration path the substeps of a subdivided step follow."""
    fs[F_BLK_X] = x0
    fs[F_BLK_V] = v0
    fs[F_BLK_CMD] = command
    x1, v1, hit = block_kinematics(fs, kin)
    return x0, v0, float(kin[IN_BLOCK, 2]), x1, v1, hit


@njit
def advance_rock(fs, d, v, idx, p, stick, bit_dir):
    """After an accepted step: the cut of bitrock.cut_step from the accepted state (bit
    position and speed, the step's rock surface) advances the hole (``fs[F_DRILLED]``) and is
    added to the period's sums."""
    dt = fs[F_DT]
    cut, forward, work, wob = cut_step(
        d[idx[it.I_BIT_W]], v[idx[it.I_BIT_TH]], stick, bit_dir,
        p[it.P_WB0] + fs[F_DRILLED], p[it.P_W0], p[it.P_KC], p[it.P_RB], p[it.P_MUS],
        p[it.P_MUC], p[it.P_GAM], fs[F_ROP_GAIN], fs[F_CONTACT_WOB], dt,
    )  # fmt: skip
    fs[F_DRILLED] += cut
    fs[F_CUT] += cut
    fs[F_CUT_ANGLE] += forward
    fs[F_BIT_WORK] += work
    fs[F_WOB_INT] += wob * dt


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
        blk_x, blk_v, blk_hit = fs[F_BLK_X], fs[F_BLK_V], AT_NO_END
        if fs[F_DW_ON] != 0.0:
            blk_x, blk_v, blk_hit = block_kinematics(fs, kin)
        om0 = fs[F_OM]
        om1 = kin[IN_ROTARY, 0]
        top_angle = fs[F_ANGLE] + 0.5 * dt * (om0 + om1)
        stick = ns[N_STICK] != 0
        bit_dir = fs[F_DIR]
        step_values(s, t1, kin, fs[F_PI], stick, bit_dir, fs[F_DRILLED])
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
        fs[F_BLK_X] = blk_x
        fs[F_BLK_V] = blk_v
        if blk_hit != AT_NO_END:
            ns[N_BLK_HIT] = blk_hit
        if fs[F_PEN_ON] != 0.0:
            advance_rock(fs, d, v, idx, p, stick, bit_dir)
    return n_sub
