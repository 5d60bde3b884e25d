"""The stepping API: a coupled ALT drill-string simulator that a real-time loop can drive.

``Simulator(cfg)`` builds the model (system.py), finds the static state (statics.py), fits the
damping (damping.py) and then advances one output period per ``advance(inputs)`` call with the
Newmark average-acceleration method and Newton iterations on the full nonlinear residual
(integrator.py). The Newton matrix (tangent + 2/dt C + 4/dt^2 M + the nodal load slopes) is kept
factorised in band storage and refreshed every ``numerics.refresh_interval_s`` or when a step
converges slowly (modified Newton, MODEL_NOTES.md §5); the residual is always the exact one, so
the converged state does not depend on the refresh schedule beyond the tolerance.

The bit's stick phase (eq 45, MODEL_NOTES.md §9) is a constraint: a slipping bit whose speed
reaches zero or reverses within a step is re-solved stuck (speed zero at the step end), and a stuck
bit breaks away, re-solving the step in slip, when the holding torque exceeds T_0 = mu_s R_b W_b.
In slip the friction is one-sided in the slip direction, with its slope in the Newton matrix.

Robustness (issue 9, docs/model.md "Numerical choices"): a step that does not converge is
re-solved with the matrix refreshed at the accepted state, then in 2, 4, ... substeps from the
exactly restored start state; only then does SolverError escape, naming the state. Controller
inputs are reconstructed between calls with physical slew limits (inputs.py), so the node, the
offline runner and resim step the model identically.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np

from . import drawworks as dwk
from . import inputs as ip
from . import integrator as it
from . import newton as nw
from . import stepping as stp
from ._jit import HAVE_NUMBA, njit
from .banded import (
    band_cholesky,
    band_solve,
    constrain_band,
    mass_diagonals,
    new_band,
    new_band_rows,
)
from .bitrock import karnopp_switch, mechanical_specific_energy, rop_gain, slip_torque
from .damping import DampingModel, build_damping
from .element import GAUSS_S, GAUSS_W, tangent_band
from .integrator import newmark_coefficients
from .mesh import DOF_PER_NODE, TH
from .statics import solve_static
from .system import N_HOLE, StringSystem, build_system


class SolverError(RuntimeError):
    """A time step did not converge, even subdivided, or the state became non-finite; the
    message names the time, the largest residual and the state (bit, WOB, stroke, inputs)."""

    def __init__(self, message: str, t_s: float) -> None:
        super().__init__(message)
        self.t_s = t_s


@dataclass
class StepInputs:
    """Inputs for one output period (REP-103 meaning; None = the config's embedded value)."""

    heave_m: float | None = None
    drift_x_m: float | None = None
    drift_y_m: float | None = None
    rotary_speed_rad_s: float | None = None
    compensator_force_n: float | None = None
    block_velocity_m_s: float | None = None  # drawworks command, up positive (drawworks.py)


INPUT_FIELDS = ip.INPUT_FIELDS


@dataclass
class StepOutputs:
    """Outputs at the end of one output period (see docs/architecture.md)."""

    t_s: float
    wob_n: float
    bit_torque_nm: float
    bit_angle_rad: float
    bit_speed_rad_s: float
    bit_twist_rad: float
    top_tension_n: float
    top_torque_nm: float
    top_displacement_m: float
    stroke_m: float
    heave_m: float
    drift_x_m: float
    drift_y_m: float
    rotary_speed_cmd_rad_s: float
    compensator_force_cmd_n: float
    rotary_speed_rad_s: float
    lateral_z_m: np.ndarray
    lateral_u_m: np.ndarray
    lateral_v_m: np.ndarray
    mid_seawater_u_m: float
    mid_seawater_v_m: float
    mid_seawater_u_speed_m_s: float
    monitor_speed_rad_s: float
    monitor_twist_rad: float
    contact_nodes: int
    contact_force_max_n: float
    wall_torque_nm: float
    hole_lateral_max_m: float  # largest radial displacement below the mudline
    hole_lateral_max_depth_m: float  # where it is
    # drilling (issue 19): period means of the cut, depths from the rig floor (z = 0)
    rop_m_s: float  # rate of penetration: hole deepened over the period / period
    depth_of_cut_m: float  # per bit revolution over the period (0: the bit did not turn)
    mse_pa: float  # Teale's mechanical specific energy at the bit (0: nothing was cut)
    bit_depth_m: float
    hole_depth_m: float  # the rock surface under the bit
    block_position_m: float  # block height in its travel range (0 = lowest)
    block_velocity_m_s: float  # up positive
    block_velocity_cmd_m_s: float  # the command that drove the period (an applied input)
    block_end_stop: bool  # an end of the travel held the block against its command
    stick: bool
    bounce: bool
    reverse: bool
    stroke_limit_hit: bool
    newton_iterations_max: int
    newton_iterations_mean: float
    steps: int
    inputs_limited: int  # inputs whose slew limit acted in this period (model/inputs.py)
    inputs_limited_total: int  # the same, summed over the run
    step_subdivisions: int  # time steps of this period re-solved subdivided
    warnings: tuple[str, ...]  # every warning of the run so far (inputs, validity), each once


@dataclass(frozen=True)
class ModelInfo:
    """What the model is: sizes, static operating point, frequencies and damping."""

    dofs: int
    n_elements: int
    n_nodes: int
    node_z_m: np.ndarray
    seawater_node_z_m: np.ndarray
    hook_load_static_n: float
    bit_position_static_m: float
    static_iterations: int
    frequencies_hz: dict[str, list[float]]
    rayleigh: dict[str, dict[str, float]]
    fluid_drag_torque_nm: float
    compensator_stiffness_n_m: float
    wave_length_m: float
    dt_s: float
    output_period_s: float
    steps_per_output: int
    backend: str


@dataclass
class _State:
    """Everything that evolves; save_state/restore_state copy it whole."""

    t_s: float
    step: int
    d: np.ndarray
    v: np.ndarray
    a: np.ndarray
    stick: bool
    bit_dir: float
    pi_integral: float
    top_angle_rad: float
    shaper: ip.ShaperState  # input reconstruction (applied values, samples, counters)
    damp_band: np.ndarray
    factor: np.ndarray
    stick_column: np.ndarray
    last_refresh_t_s: float
    slow_steps: int
    refreshes: int
    slip_sigma: float = 0.0  # slip-torque slope term of the Newton matrix (rank one)
    # d_n minus its Newmark predictor: the last step's Newton correction, which the next
    # step's predictor extrapolates (Simulator._attempt_args); zero after a subdivided step
    increment: np.ndarray | None = None
    subdivisions: int = 0
    extras: dict = field(default_factory=dict)
    # drilling (issue 19): the hole deepened since the start (moves the rock surface of A30),
    # the block's height, velocity and the velocity command of the period (drawworks.py)
    drilled_m: float = 0.0
    block_position_m: float = 0.0
    block_velocity_m_s: float = 0.0
    block_command_m_s: float = 0.0


def _build_parameters(system: StringSystem) -> tuple[np.ndarray, np.ndarray]:
    cfg = system.cfg
    p = np.zeros(it.N_P)
    p[it.P_DT] = cfg.numerics.dt_s
    p[it.P_RHO_W] = cfg.fluids.seawater_density_kg_m3
    p[it.P_CM] = cfg.sea.inertia_coefficient
    wv = cfg.sea.waves
    if wv.enabled:
        p[it.P_WAVE_H] = wv.height_m
        p[it.P_WAVE_OM] = 2.0 * math.pi / wv.period_s
        p[it.P_WAVE_K] = system.wave_number_rad_m
    p[it.P_WAVE_CX] = math.cos(wv.direction_rad)
    p[it.P_WAVE_CY] = math.sin(wv.direction_rad)
    p[it.P_DEPTH] = cfg.well.water_depth_m
    p[it.P_CUR_CX] = math.cos(cfg.sea.current.direction_rad)
    p[it.P_CUR_CY] = math.sin(cfg.sea.current.direction_rad)
    p[it.P_MU_W] = cfg.well.wall_friction
    p[it.P_VREG_W] = cfg.well.friction_velocity_m_s
    br = cfg.bit_rock
    p[it.P_KC] = br.rock_stiffness_n_m
    p[it.P_W0] = br.wob_static_n
    p[it.P_RB] = br.bit_radius_m
    p[it.P_MUS] = br.static_friction
    p[it.P_MUC] = br.coulomb_friction
    p[it.P_GAM] = br.decay_s_rad
    comp = cfg.compensator
    p[it.P_COMP_ON] = 1.0 if comp.enabled else 0.0
    p[it.P_KT] = system.k_gas_n_m
    p[it.P_BDAMP] = comp.damping_coefficient
    p[it.P_ALPHA] = comp.damping_exponent
    p[it.P_VREG_C] = comp.velocity_regularisation_m_s
    if comp.stroke_limits_m is not None:
        p[it.P_SMIN], p[it.P_SMAX] = comp.stroke_limits_m
    p[it.P_KSTOP] = comp.end_stop_stiffness_n_m
    td = cfg.top_drive
    p[it.P_TD_PI] = 1.0 if td.mode == "pi" else 0.0
    p[it.P_KP] = td.kp_nm_s_rad
    p[it.P_KI] = td.ki_nm_rad
    p[it.P_TLIM] = td.torque_limit_nm
    p[it.P_REL_TORSION] = 1.0 if cfg.damping.torsion_reference == "relative" else 0.0
    idx = np.array([system.top_w, system.top_th, system.bit_w, system.bit_th], dtype=np.int64)
    return p, idx


class Simulator:
    """Coupled ALT finite-element drill-string, advanced one output period at a time."""

    def __init__(self, cfg) -> None:
        self.cfg = cfg
        num = cfg.numerics
        self.dt_s = float(num.dt_s)
        self.steps_per_output = max(1, round(num.output_period_s / num.dt_s))
        self.output_period_s = self.steps_per_output * self.dt_s
        _, self._c1, self._c2 = newmark_coefficients(self.dt_s, num.newmark_gamma)
        self.system = sys_ = build_system(cfg)
        self._drawworks = dwk.DrawworksLimits.from_config(cfg)
        self._p, self._idx = _build_parameters(sys_)
        n = sys_.n_dofs
        self._pi_mode = cfg.top_drive.mode == "pi"
        presc = list(sys_.top_lateral) + list(sys_.lateral_fixed)
        if not self._pi_mode:
            presc.append(sys_.top_th)
        if not cfg.compensator.enabled:
            presc.append(sys_.top_w)
        self._presc = np.array(sorted(set(int(x) for x in presc)), dtype=np.int64)
        self._free = np.ones(n, dtype=bool)
        self._free[self._presc] = False
        self._free_stick = self._free.copy()
        self._free_stick[sys_.bit_th] = False
        self._tol_force = num.newton_tolerance * max(
            float(np.max(np.abs(sys_.gravity_load_n))), cfg.bit_rock.wob_static_n
        )

        # Static state (eq 46). Top: platform offset S(0), no heave, no twist.
        self._kin_mode_embedded, self._kin_par_embedded = self._embedded_path()
        emb = self.embedded_inputs(0.0)
        static_presc = np.array(sorted(set(self._presc) | {sys_.top_w, sys_.top_th}))
        values = self._prescribed_values(static_presc, emb, 0.0)
        self.static = solve_static(
            sys_, self._p, self._idx, static_presc, values, tol=num.static_tolerance
        )
        self._p[it.P_FT0] = self.static.hook_load_n
        self._p[it.P_WB0] = self.static.bit_position_m
        kt = new_band(n)
        tangent_band(self.static.d, sys_.elem, sys_.flags, GAUSS_S, GAUSS_W, kt)
        self.damping: DampingModel = build_damping(sys_, kt)
        self._c_rigid = self.damping.rigid_rotation_force
        # M in the form the residual's M a + C v multiplies fastest (banded.mass_diagonals)
        self._mass_m = mass_diagonals(self.system.mass_band)
        self._work = it.empty_work_arrays(n, sys_.mesh.n_nodes)
        self._d1 = np.zeros(n)
        self._no_increment = np.zeros(n)  # the plain Newmark predictor (``_attempt_args``)
        self._increment1 = np.zeros(n)  # the correction of the step being solved
        self._status = np.ones(1)  # newton.attempt: 1.0 when the top and bit are finite
        self._v1 = np.zeros(n)
        self._a1 = np.zeros(n)
        self._react = np.zeros(3)
        self._rho = np.ones(1)  # measured contraction rate of modified Newton (newton.iterate)
        # Newton iterations (calls), residual evaluations, corrections and calls of the
        # compiled stepping loop so far (read by `drillstring-sim bench`)
        self.newton_counts = np.zeros(4, dtype=np.int64)
        # prescribed top DOFs and their (value, rate, acceleration) of the step (newton.predict)
        self._top_dofs = np.array([*sys_.top_lateral, sys_.top_th, sys_.top_w], dtype=np.int64)
        self._top_mask = np.array(
            [True] * 4 + [not self._pi_mode, not cfg.compensator.enabled], dtype=np.bool_
        )
        self._top = np.zeros((3, nw.N_TOP))
        self._fixed = np.asarray(sys_.lateral_fixed, dtype=np.int64)
        # The period's input path (stepping.input_kinematics, set by _set_kinematics) and the
        # state the compiled stepping loop reads and writes (stepping.run_steps, _run_steps).
        # ``compiled_steps`` False runs every step through the Python path instead (the same
        # bits, tests/test_model_speed.py; for tests and debugging).
        self._kin_mode = self._kin_mode_embedded.copy()
        self._kin_par = self._kin_par_embedded.copy()
        self._kin = np.zeros((stp.N_IN, 3))
        br = cfg.bit_rock
        self._fs = np.zeros(stp.N_F)
        self._fs[stp.F_DT] = self.dt_s
        self._fs[stp.F_REFRESH_INTERVAL] = num.refresh_interval_s
        self._fs[stp.F_STICK_VEL] = br.stick_velocity_rad_s
        self._fs[stp.F_BIT_RADIUS] = br.bit_radius_m
        self._fs[stp.F_MU_STATIC] = br.static_friction
        pen = br.penetration
        self._pen_on = pen.model == "detournay"
        self._fs[stp.F_PEN_ON] = 1.0 if self._pen_on else 0.0
        self._fs[stp.F_ROP_GAIN] = rop_gain(br.bit_radius_m, pen.drilling_strength_pa)
        self._fs[stp.F_CONTACT_WOB] = pen.contact_wob_n
        dw = self._drawworks
        self._dw_on = dw.enabled
        self._fs[stp.F_DW_ON] = 1.0 if dw.enabled else 0.0
        self._fs[stp.F_BLK_VMAX] = dw.speed_limit_m_s
        self._fs[stp.F_BLK_AMAX] = dw.acceleration_limit_m_s2
        self._fs[stp.F_BLK_LO] = dw.lower_m
        self._fs[stp.F_BLK_HI] = dw.upper_m
        self._fs[stp.F_BLK_X0] = dw.initial_position_m
        self._blk_step = (0.0, 0.0, 0.0, 0.0, 0.0, 0)  # the step's x0, v0, acc, x1, v1, hit
        self._bit_z_m = float(sys_.mesh.node_z_m[sys_.bit_w // DOF_PER_NODE])
        self._ns = np.zeros(stp.N_N, dtype=np.int64)
        self._ns[stp.N_PI_MODE] = 1 if self._pi_mode else 0
        self.compiled_steps = True
        w = self._work
        # stepping.run_steps's arguments that are the same arrays for the simulator's life
        self._loop_args = (
            self._kin_mode, self._kin_par, self._kin, self._fs, self._ns, self._fixed,
            self._top_dofs, self._top_mask, self._top, self._mass_m, self._c_rigid,
            sys_.elem, sys_.flags, GAUSS_S, GAUSS_W, sys_.gravity_load_n, sys_.node, self._p,
            self._idx, w["s"], w["r"], w["diag"], w["knode"], w["delta"], self._free,
            self._free_stick, self._tol_force, self._rho, self._react, self.newton_counts,
            self._status,
        )  # fmt: skip

        # The paper's start: twist zero, bit stuck, the rotary starting at t = 0 (§2.7).
        d0 = self.static.d.copy()
        v0 = np.zeros(n)
        stick, bit_dir, top_torque = True, 1.0, 0.0
        rotary0 = 0.0
        if num.initial_state == "steady_rotation" and cfg.top_drive.rotary_speed_rad_s != 0.0:
            # The twisted start is a static state of its own (the twist shortens the string
            # through the w' theta'^2 term of eq 25): its bit position and hook load are the
            # WOB and compensator references, so that W_b(0) = W_b0 and s(0) = 0 exactly.
            twisted = self._steady_rotation_start(static_presc, values)
            d0, v0, top_torque = twisted.d, self._spin_velocity(), twisted.top_torque_nm
            self.static = twisted
            self._p[it.P_FT0] = twisted.hook_load_n
            self._p[it.P_WB0] = twisted.bit_position_m
            stick = False
            rotary0 = emb.rotary_speed_rad_s
            bit_dir = 1.0 if rotary0 >= 0.0 else -1.0
        # (a steady rotation at 0 rad/s is the static state, bit stuck: nothing to twist)
        self._limits = ip.InputLimits.from_config(cfg)
        self.input_limits = self._limits  # public: the ROS boundary may check with the same
        self._hole_nodes = np.nonzero(sys_.node[:, N_HOLE] != 0.0)[0]
        # index arrays of the per-period outputs (_outputs), built once
        self._hole_u = DOF_PER_NODE * self._hole_nodes
        self._sea_u = DOF_PER_NODE * sys_.seawater_nodes
        self._sea_v = self._sea_u + 2
        self._sea_z = sys_.mesh.node_z_m[sys_.seawater_nodes]
        self.string_stiffness_n_m = self._axial_stiffness()
        applied = {
            "heave_m": emb.heave_m,
            "drift_x_m": emb.drift_x_m,
            "drift_y_m": emb.drift_y_m,
            "rotary_speed_rad_s": rotary0,
            "compensator_force_n": 0.0,
        }
        # PI top drive: the integral starts where it holds the initial surface torque.
        ki = cfg.top_drive.ki_nm_rad
        pi_int = top_torque / ki if (self._pi_mode and ki > 0.0) else 0.0
        top_angle = 0.0
        self._st = _State(
            t_s=0.0,
            step=0,
            d=d0,
            v=v0,
            a=np.zeros(n),
            stick=stick,
            bit_dir=bit_dir,
            pi_integral=pi_int,
            top_angle_rad=top_angle,
            shaper=ip.new_state(applied),
            # row-major, as the residual's product M a + C v reads it (banded.new_band_rows)
            damp_band=np.array(self.damping.linear_band, order="C"),
            factor=new_band(n),
            stick_column=np.zeros(n),
            last_refresh_t_s=0.0,
            slow_steps=0,
            refreshes=0,
            increment=np.zeros(n),
            block_position_m=self._drawworks.initial_position_m,
            block_command_m_s=self._drawworks.block_velocity_m_s if self._dw_on else 0.0,
        )
        self._last_om = rotary0
        self._bad_matrix_dof = -1
        self._initial_acceleration()
        if not self._refresh(self._st.d, self._st.v):
            raise SolverError(
                f"Newton matrix not positive definite at DOF {self._bad_matrix_dof} in the "
                "initial state",
                0.0,
            )
        k_wave = sys_.wave_number_rad_m
        self.info = ModelInfo(
            dofs=n,
            n_elements=sys_.mesh.n_elements,
            n_nodes=sys_.mesh.n_nodes,
            node_z_m=sys_.mesh.node_z_m.copy(),
            seawater_node_z_m=sys_.mesh.node_z_m[sys_.seawater_nodes].copy(),
            hook_load_static_n=self.static.hook_load_n,
            bit_position_static_m=self.static.bit_position_m,
            static_iterations=self.static.iterations,
            frequencies_hz=self.damping.frequencies_hz,
            rayleigh={
                k: {"alpha_1_s": r.alpha_1_s, "beta_s": r.beta_s}
                for k, r in (
                    ("axial", self.damping.axial),
                    ("lateral", self.damping.lateral),
                    ("torsion", self.damping.torsion),
                )
            },
            fluid_drag_torque_nm=self.damping.fluid_drag_torque_nm(
                cfg.top_drive.rotary_speed_rad_s
            ),
            compensator_stiffness_n_m=sys_.k_gas_n_m,
            wave_length_m=2.0 * math.pi / k_wave,
            dt_s=self.dt_s,
            output_period_s=self.output_period_s,
            steps_per_output=self.steps_per_output,
            backend="numba" if HAVE_NUMBA else "python",
        )

    # ------------------------------------------------------------------ inputs
    @property
    def t_s(self) -> float:
        return self._st.t_s

    def embedded_inputs(self, t_s: float) -> StepInputs:
        """The config's platform motion (eqs 40-41) and rotary speed at ``t_s`` (the embedded
        path the steps follow without a controller: ``_embedded_path``)."""
        kin = np.empty((stp.N_IN, 3))
        stp.input_kinematics(t_s, self._kin_mode_embedded, self._kin_par_embedded, kin)
        values = kin[: len(INPUT_FIELDS), 0].tolist()
        return StepInputs(
            **dict(zip(INPUT_FIELDS, values, strict=True)),
            block_velocity_m_s=self._drawworks.block_velocity_m_s,
        )

    def _prescribed_values(self, dofs: np.ndarray, inp: StepInputs, top_angle: float) -> np.ndarray:
        """Values of prescribed DOFs for the static solve (model frame: y_model = -y_ros)."""
        vals = np.zeros(dofs.size)
        sys_ = self.system
        lookup = {
            int(sys_.top_lateral[0]): inp.drift_x_m,
            int(sys_.top_lateral[2]): -inp.drift_y_m,
            sys_.top_w: -inp.heave_m,
            sys_.top_th: top_angle,
        }
        for k, dof in enumerate(dofs):
            vals[k] = lookup.get(int(dof), 0.0)
        return vals

    # ------------------------------------------------------------------ set-up helpers
    def _initial_acceleration(self) -> None:
        """a0 from M a0 = -R(d0, v0, 0) on the free DOFs (consistent start)."""
        st = self._st
        w = self._work
        self._fill_step_values(w["s"], 0.0, self._kin_at(0.0))
        it.residual(
            st.d,
            st.v,
            np.zeros_like(st.a),
            self.system.mass_band,
            st.damp_band,
            self._c_rigid,
            self.system.elem,
            self.system.flags,
            GAUSS_S,
            GAUSS_W,
            self.system.gravity_load_n,
            self.system.node,
            self._p,
            self._idx,
            w["s"],
            w["r"],
            w["diag"],
            w["knode"],
        )
        it.free_norm(w["r"], self._free_stick if st.stick else self._free)
        mb = self.system.mass_band.copy()
        constrain_band(mb, self._presc)
        if st.stick:
            constrain_band(mb, np.array([self.system.bit_th]))
        lb = new_band(mb.shape[1])
        info = band_cholesky(mb, lb)
        if info != 0:
            raise SolverError(f"mass matrix not positive definite at DOF {info - 1}", 0.0)
        a0 = np.zeros_like(st.a)
        band_solve(lb, -w["r"], a0)
        st.a[:] = np.where(self._free_stick if st.stick else self._free, a0, 0.0)

    def _spin_velocity(self) -> np.ndarray:
        spin = np.zeros(self.system.n_dofs)
        spin[TH::DOF_PER_NODE] = self.cfg.top_drive.rotary_speed_rad_s
        return spin

    def _axial_stiffness(self) -> float:
        """Static axial stiffness of string and rock in series at the top (N/m)."""
        mesh = self.system.mesh
        sec = [mesh.sections[i] for i in mesh.elem_segment]
        ea = np.array([s.youngs_modulus_pa * s.area_m2 for s in sec])
        compliance = float(np.sum(mesh.elem_length_m / ea))
        return 1.0 / (compliance + 1.0 / self.cfg.bit_rock.rock_stiffness_n_m)

    def _steady_rotation_start(self, static_presc: np.ndarray, values: np.ndarray):
        """A start from steady rotation: twist holding the slip torque at the rotary speed and
        the torsional damping drag, every section spinning at Omega (MODEL_NOTES.md §10).
        Returns the twisted StaticState."""
        cfg = self.cfg
        om = cfg.top_drive.rotary_speed_rad_s
        br = cfg.bit_rock
        mu = br.coulomb_friction + (br.static_friction - br.coulomb_friction) * math.exp(
            -br.decay_s_rad * abs(om)
        )
        t_slip = math.copysign(mu * br.bit_radius_m * br.wob_static_n, om)
        drag = np.zeros(self.system.n_dofs)
        if cfg.damping.torsion_reference == "absolute":
            drag = self._c_rigid * om
        return solve_static(
            self.system,
            self._p,
            self._idx,
            static_presc,
            values,
            tol=cfg.numerics.static_tolerance,
            extra_load=-drag,
            bit_torque_nm=t_slip,
        )

    # ------------------------------------------------------------------ Newton matrix
    def _refresh(self, d: np.ndarray, v: np.ndarray) -> bool:
        """Rebuild and factorise the Newton matrix at (d, v); False if it is not positive
        definite (the caller re-solves the step subdivided: a shorter step weights the mass
        matrix more).

        Should the matrix not be positive definite, its diagonal is first raised by a growing
        multiple of itself (up to 100 %) until it factorises: the residual is the exact one,
        so modified Newton still converges to the same state, only slower."""
        st = self._st
        sys_ = self.system
        n = sys_.n_dofs
        kb = new_band(n)
        tangent_band(d, sys_.elem, sys_.flags, GAUSS_S, GAUSS_W, kb)
        c1, c2 = self._c1, self._c2
        w = self._work
        diag = w["diag"]
        slope_dofs = [sys_.bit_w]
        slopes = [diag[it.D_DWOB]]
        if self.cfg.compensator.enabled:
            slope_dofs.append(sys_.top_w)
            slopes.append(diag[it.D_KCOMP] + c1 * diag[it.D_CCOMP])
        if self._pi_mode:
            slope_dofs.append(sys_.top_th)
            slopes.append(-c1 * diag[it.D_DTMOTOR])
        dm = self.damping
        st.damp_band = new_band_rows(n)
        keff = new_band(n)
        nw.newton_matrix(
            kb,
            dm.linear_stiffness_band,
            dm.sqrt_beta,
            dm.linear_band,
            sys_.mass_band,
            w["knode"],
            c1,
            c2,
            np.array(slope_dofs, dtype=np.int64),
            np.array(slopes),
            self._presc,
            st.damp_band,
            keff,
        )
        info = band_cholesky(keff, st.factor)
        shift = 1e-3
        while info != 0:
            if shift > 1.0:
                self._bad_matrix_dof = info - 1
                st.last_refresh_t_s = -math.inf  # refresh again before the next step
                return False
            k_shift = keff.copy()
            k_shift[0] *= 1.0 + shift
            info = band_cholesky(k_shift, st.factor)
            shift *= 10.0
        e = np.zeros(n)
        e[sys_.bit_th] = 1.0
        band_solve(st.factor, e, st.stick_column)
        # The slip torque's slope dT_b/dphi_dot (falling friction, eq 45/A29, one-sided in the
        # slip direction: bitrock.slip_torque) enters as a rank-one term sigma e e^T applied by
        # Sherman-Morrison in newton.correct, with the column K^-1 e that the stick constraint uses
        # anyway. It is negative; it is bounded so that K + sigma e e^T keeps at least half of
        # its stiffness on the bit (1 + sigma (K^-1)_bb >= 0.5): where the friction slope
        # exceeds that (WOB of MN), the matrix is an underestimate and Newton still converges
        # on the exact residual, whereas an overestimate would overshoot. A stuck bit takes no
        # slope: at breakaway the speed grows and the slope decays (A29).
        br = self.cfg.bit_rock
        _, slope = slip_torque(
            float(v[sys_.bit_th]),
            st.bit_dir,
            float(diag[it.D_WOB]),
            br.bit_radius_m,
            br.static_friction,
            br.coulomb_friction,
            br.decay_s_rad,
        )
        g = float(st.stick_column[sys_.bit_th])
        st.slip_sigma = 0.0 if (st.stick or g <= 0.0) else max(c1 * slope, -0.5 / g)
        st.last_refresh_t_s = st.t_s
        st.refreshes += 1
        return True

    def _refresh_at_state(self) -> bool:
        """Refresh at the accepted state, with the nodal slopes (contact, WOB) evaluated there,
        not at the last Newton iterate (which, after a failed step, is the diverged one)."""
        st = self._st
        sys_ = self.system
        w = self._work
        it.residual(
            st.d,
            st.v,
            st.a,
            self._mass_m,
            st.damp_band,
            self._c_rigid,
            sys_.elem,
            sys_.flags,
            GAUSS_S,
            GAUSS_W,
            sys_.gravity_load_n,
            sys_.node,
            self._p,
            self._idx,
            w["s"],
            w["delta"],
            w["diag"],
            w["knode"],
        )
        return self._refresh(st.d, st.v)

    # ------------------------------------------------------------------ stepping
    def _embedded_path(self) -> tuple[np.ndarray, np.ndarray]:
        """The inputs' path without a controller (stepping.input_kinematics modes and
        parameters): the heave and drift of the embedded motion (eqs 40-41), the rotary speed
        of the configured ramp, no compensator force."""
        pf = self.cfg.platform
        dr, hv = pf.drift, pf.heave
        td = self.cfg.top_drive
        drift = (dr.mean_m, dr.amplitude_m, dr.period_s, dr.phase_rad)
        rows = (
            (stp.KIN_HEAVE, (hv.amplitude_m, hv.period_s, hv.phase_rad)),
            (stp.KIN_DRIFT, (*drift, math.cos(dr.direction_rad))),
            (stp.KIN_DRIFT, (*drift, math.sin(dr.direction_rad))),
            (stp.KIN_RAMP, (td.rotary_speed_rad_s, td.ramp_time_s)),
            (stp.KIN_ZERO, ()),
            (stp.KIN_ZERO, ()),  # the block travel: stepping.block_kinematics writes it
        )
        mode = np.empty(stp.N_IN, dtype=np.int64)
        par = np.zeros((stp.N_IN, stp.N_KIN_PAR))
        for f, (m, values) in enumerate(rows):
            mode[f] = m
            par[f, : len(values)] = values
        return mode, par

    def _set_kinematics(self, plan: ip.PeriodPlan | None) -> None:
        """The input path of the coming period (stepping.input_kinematics): a controller input
        with a plan follows its line (inputs.py), the others their embedded path."""
        mode, par = self._kin_mode, self._kin_par
        mode[:] = self._kin_mode_embedded
        par[:] = self._kin_par_embedded
        if plan is None:
            return
        for f, name in enumerate(INPUT_FIELDS):
            rate = plan.rate.get(name)
            if rate is not None:
                mode[f] = stp.KIN_PLAN
                par[f, 0] = plan.start[name]
                par[f, 1] = rate
                par[f, 2] = plan.t0_s

    def _kin_at(self, t_s: float, out: np.ndarray | None = None) -> np.ndarray:
        """(value, rate, acceleration) of every input (rows in the order of INPUT_FIELDS) at
        ``t_s`` on the period's path (``_set_kinematics``), into ``out`` or a new array."""
        kin = np.empty((stp.N_IN, 3)) if out is None else out
        stp.input_kinematics(t_s, self._kin_mode, self._kin_par, kin)
        return kin

    def _fill_step_values(self, s: np.ndarray, t1: float, kin: np.ndarray) -> None:
        st = self._st
        stp.step_values(s, t1, kin, st.pi_integral, st.stick, st.bit_dir, st.drilled_m)

    def _block_kinematics(self, kin: np.ndarray) -> None:
        """The block's time step from the accepted state into ``kin``'s block row
        (stepping.block_kinematics, as run_steps does); kept in ``_blk_step`` until the step
        is accepted (``_python_step``) and for the substeps of a subdivided step."""
        st, fs = self._st, self._fs
        fs[stp.F_BLK_X] = st.block_position_m
        fs[stp.F_BLK_V] = st.block_velocity_m_s
        fs[stp.F_BLK_CMD] = st.block_command_m_s
        x1, v1, hit = stp.block_kinematics(fs, kin)
        acc = float(kin[stp.IN_BLOCK, 2])
        self._blk_step = (st.block_position_m, st.block_velocity_m_s, acc, x1, v1, hit)

    def _block_row_at(self, kin: np.ndarray, tau_s: float, last: bool) -> None:
        """The block row of a substep ``tau_s`` into the step (the step's end values on the
        last substep), on the path of ``_blk_step``."""
        x0, v0, acc, x1, v1, _ = self._blk_step
        x, v = (x1, v1) if last else dwk.block_at(x0, v0, acc, tau_s)
        kin[stp.IN_BLOCK, 0] = x - self._drawworks.initial_position_m
        kin[stp.IN_BLOCK, 1] = v
        kin[stp.IN_BLOCK, 2] = acc

    def _prescribed_top(
        self, kin: np.ndarray, top_angle: float, top_speed: float, top_acc: float
    ) -> None:
        """The prescribed top motion of the step into ``self._top`` (stepping.prescribed_top)."""
        stp.prescribed_top(kin, top_angle, top_speed, top_acc, self._top)

    def _attempt(self, stick: bool, exact_end: bool, extrapolate: bool = True) -> int:
        """One attempt at the step (newton.attempt: predict, iterate to convergence, the
        correction for the next step's predictor into ``_increment1``, the finite check into
        ``_status``); returns the number of corrections or -1."""
        return nw.attempt(*self._attempt_args(stick, exact_end, extrapolate))

    def _attempt_args(self, stick: bool, exact_end: bool, extrapolate: bool = True) -> tuple:
        """The arguments of newton.attempt for this step from the accepted state, with the
        prescribed top motion of ``_prescribed_top`` and the bit held if stuck.
        ``extrapolate``: the predictor adds the last step's correction
        (``_StepState.increment``); the re-solves of a step that failed start from the plain
        Newmark predictor, as the model did before issue 11."""
        st = self._st
        sys_ = self.system
        w = self._work
        return (
            st.d,
            st.v,
            st.a,
            self.dt_s,
            st.increment if extrapolate else self._no_increment,
            self._fixed,
            self._top_dofs,
            self._top_mask,
            self._top,
            stick,
            self._d1,
            self._v1,
            self._a1,
            self._mass_m,
            st.damp_band,
            self._c_rigid,
            sys_.elem,
            sys_.flags,
            GAUSS_S,
            GAUSS_W,
            sys_.gravity_load_n,
            sys_.node,
            self._p,
            self._idx,
            w["s"],
            w["r"],
            w["diag"],
            w["knode"],
            st.factor,
            w["delta"],
            st.stick_column,
            st.slip_sigma,
            self._free_stick if stick else self._free,
            self._c1,
            self._c2,
            self._tol_force,
            self.cfg.numerics.max_newton_iterations,
            exact_end,
            self._rho,
            self._react,
            self.newton_counts,
            self._increment1,
            self._status,
        )

    def _solve_step(self, t1: float, kin, top_angle, top_speed, top_acc, exact_end: bool) -> int:
        """One time step with the Karnopp stick/slip switching of eq 45; returns the Newton
        corrections, or -1 if Newton did not converge (even after a matrix refresh at the last
        good state). The state ``self._st`` is untouched until the caller accepts the step,
        except the stick flag and slip direction, set to those the result was solved with."""
        st = self._st
        sys_ = self.system
        bth = sys_.bit_th
        br = self.cfg.bit_rock
        w = self._work
        stick, bit_dir = st.stick, st.bit_dir
        total = 0
        self._prescribed_top(kin, top_angle, top_speed, top_acc)
        for _attempt in range(4):
            w["s"][it.S_BIT_STICK] = 1.0 if stick else 0.0
            w["s"][it.S_BIT_DIR] = bit_dir
            n_it = self._attempt(stick, exact_end)
            if n_it < 0:
                # Refresh the Newton matrix at the last good state and try once more.
                if not self._refresh_at_state():
                    return -1
                n_it = self._attempt(stick, exact_end, extrapolate=False)
                if n_it < 0:
                    return -1
            total += n_it
            solved = (stick, bit_dir)
            # react[2]: the torque the rock must supply to hold the bit
            keep, stick, bit_dir = karnopp_switch(
                stick, bit_dir, self._v1[bth], self._react[2], w["diag"][it.D_WOB],
                br.bit_radius_m, br.static_friction, br.stick_velocity_rad_s,
            )  # fmt: skip
            if keep:
                break
        else:
            # Stick and slip both rejected four times (a bit at the edge of breakaway): keep
            # the state solved last with the flags it was solved with; the next step decides.
            stick, bit_dir = solved
        st.stick, st.bit_dir = stick, bit_dir
        return total

    def _set_dt(self, dt_s: float) -> None:
        self.dt_s = dt_s
        self._fs[stp.F_DT] = dt_s
        _, self._c1, self._c2 = newmark_coefficients(dt_s, self.cfg.numerics.newmark_gamma)
        self._p[it.P_DT] = dt_s

    def _subdivided_step(self, t1: float, om0: float) -> tuple[int, float]:
        """Re-solve the step from the current state to ``t1`` in 2, 4, ... substeps, up to
        2**numerics.max_step_subdivision_levels, restoring the step's start state exactly
        before each level. Leaves the result in the trial arrays (as ``_solve_step`` does) and
        returns (Newton corrections, top angle at t1); raises SolverError naming the state if
        the finest level fails too."""
        st = self._st
        w = self._work
        dt_full = self.dt_s
        t_start = st.t_s
        # the last full step's correction is no prediction of a substep's: plain predictor
        # (``advance`` leaves it zero, so the step after this one starts plain too)
        st.increment[:] = 0.0
        saved = (
            st.d.copy(),
            st.v.copy(),
            st.a.copy(),
            st.stick,
            st.bit_dir,
            st.pi_integral,
        )
        total = 0
        ok = False
        angle = st.top_angle_rad
        for level in range(1, self.cfg.numerics.max_step_subdivision_levels + 1):
            m = 2**level
            h = (t1 - t_start) / m
            self._set_dt(h)
            ok = self._refresh_at_state()
            om_prev = om0
            angle = st.top_angle_rad
            for j in range(m if ok else 0):
                tj = t1 if j == m - 1 else t_start + (j + 1) * h
                kin = self._kin_at(tj)
                if self._dw_on:
                    self._block_row_at(kin, tj - t_start, j == m - 1)
                om1 = float(kin[stp.IN_ROTARY, 0])
                angle_j = angle + 0.5 * h * (om_prev + om1)
                self._fill_step_values(w["s"], tj, kin)
                n_it = self._solve_step(tj, kin, angle_j, om1, (om1 - om_prev) / h, True)
                if n_it < 0 or self._status[0] == 0.0:
                    ok = False
                    break
                total += n_it
                angle, om_prev = angle_j, om1
                if j < m - 1:  # accept the substep
                    st.d[:] = self._d1
                    st.v[:] = self._v1
                    st.a[:] = self._a1
                    if self._pi_mode:
                        st.pi_integral = float(w["diag"][it.D_PI_INT])
            if ok:
                break
            st.d[:], st.v[:], st.a[:] = saved[0], saved[1], saved[2]
            st.stick, st.bit_dir, st.pi_integral = saved[3], saved[4], saved[5]
        self._set_dt(dt_full)
        st.slow_steps = 1  # refactorise with the full step before the next one
        st.subdivisions += 1
        if not ok:
            raise SolverError(self._divergence_message(t1), t1)
        return total, angle

    def _state_text(self) -> str:
        st = self._st
        sys_ = self.system
        diag = self._work["diag"]
        sh = st.shaper
        inputs = ", ".join(f"{k} {sh.value[k]:.6g}" for k in INPUT_FIELDS)
        top = f"top w {st.d[sys_.top_w]:.6g} m"
        if self.cfg.compensator.enabled:  # stroke z down from the platform (of the step)
            stroke = st.d[sys_.top_w] - self._work["s"][it.S_WPLAT]
            top += f", stroke {stroke:.4g} m, top tension {diag[it.D_FCOMP]:.4g} N"
        return (
            f"state at t = {st.t_s:.4f} s: bit {'stuck' if st.stick else 'slipping'}, bit "
            f"speed {st.v[sys_.bit_th]:.4g} rad/s, WOB {diag[it.D_WOB]:.6g} N, {top}, "
            f"applied inputs: {inputs}"
        )

    def _divergence_message(self, t1: float) -> str:
        r = self._work["r"]
        worst = int(np.argmax(np.abs(np.nan_to_num(r, nan=np.inf))))
        node, kind = divmod(worst, DOF_PER_NODE)
        names = ("u", "u'", "v", "v'", "w", "theta_z")
        z = self.system.mesh.node_z_m[node]
        levels = self.cfg.numerics.max_step_subdivision_levels
        if self._bad_matrix_dof >= 0:
            node_b, kind_b = divmod(self._bad_matrix_dof, DOF_PER_NODE)
            self._bad_matrix_dof = -1
            return (
                f"time step to t = {t1:.4f} s failed even in {2**levels} substeps: Newton "
                f"matrix not positive definite on {names[kind_b]} at node {node_b} (depth "
                f"{self.system.mesh.node_z_m[node_b]:.1f} m); {self._state_text()}"
            )
        return (
            f"time step to t = {t1:.4f} s did not converge in "
            f"{self.cfg.numerics.max_newton_iterations} Newton iterations, even in "
            f"{2**levels} substeps: largest residual {abs(r[worst]):.3e} on {names[kind]} at "
            f"node {node} (depth {z:.1f} m); {self._state_text()}"
        )

    def _plan(self, inputs: StepInputs | None) -> ip.PeriodPlan | None:
        """The reconstructed path of the controller inputs over the coming period."""
        if inputs is None:
            return None
        samples = {}
        for name in INPUT_FIELDS:
            val = getattr(inputs, name)
            if val is not None:
                samples[name] = float(val)
        if not samples:
            return None
        sh = self._st.shaper
        force = samples.get("compensator_force_n")
        if force is not None and force != 0.0:
            self._check_force(force)
        return ip.plan_period(sh, self._limits, self._st.t_s, self.output_period_s, samples)

    def _block_command(self, inputs: StepInputs | None) -> int:
        """The block velocity command of the coming period into the state (the embedded
        ``drawworks.block_velocity_m_s`` when ``inputs`` gives none), held over the period
        (drawworks.py). A command that is not a finite number is refused (warned once; the
        block keeps the last command), one beyond the drive's speed limit is warned once and
        driven at the limit (the period counts as input-limited: returns 1, else 0); with the
        drawworks disabled a command is warned about once and ignored."""
        st = self._st
        sh = st.shaper
        dw = self._drawworks
        value = None if inputs is None else inputs.block_velocity_m_s
        if value is None:
            if not dw.enabled:
                return 0
            cmd = dw.block_velocity_m_s
        else:
            try:
                cmd = float(value)
            except (TypeError, ValueError):
                cmd = math.nan
            if not math.isfinite(cmd):
                ip.warn_once(
                    sh,
                    "block:not_finite",
                    f"block velocity command {value!r} is not a finite number: refused, the "
                    f"block keeps its command of {st.block_command_m_s:g} m/s",
                )
                return 0
            if not dw.enabled:
                if cmd != 0.0:
                    ip.warn_once(
                        sh,
                        "block:disabled",
                        "block velocity command ignored: drawworks.enabled is false (the "
                        "paper's fixed top)",
                    )
                return 0
        st.block_command_m_s = cmd
        if abs(cmd) > dw.speed_limit_m_s:
            ip.warn_once(
                sh,
                "block:speed",
                f"block velocity command {cmd:g} m/s is beyond the drive's speed limit "
                f"(drawworks.speed_limit_m_s = {dw.speed_limit_m_s:g} m/s): driven at the limit",
            )
            return 1
        return 0

    def _check_force(self, force_n: float) -> None:
        sh = self._st.shaper
        if not self.cfg.compensator.enabled:
            ip.warn_once(
                sh,
                "force:disabled",
                "compensator force command ignored: compensator.enabled is false",
            )
            return
        stroke = ip.steady_stroke_m(
            force_n,
            self.system.k_gas_n_m,
            self.string_stiffness_n_m,
            self.cfg.bit_rock.wob_static_n,
        )
        lim = self._limits.plausible_stroke_m
        if stroke > lim:
            ip.warn_once(
                sh,
                "force:stroke",
                f"compensator force command {force_n:g} N would move the stroke by "
                f"{stroke:.3g} m in steady state, more than a compensator of "
                f"+/-{lim:g} m stroke allows (inputs.plausible_stroke_m)",
            )

    def refresh_ahead(self) -> bool:
        """Do now the Newton-matrix refresh that the next :meth:`advance` would do before its
        first step (every ``numerics.refresh_interval_s``, or after a slow step): at the same
        state, so the results are the same to the bit (tests/test_model_speed.py). A real-time
        caller calls this in its spare time (``sim_node``: right after a period is computed),
        so that the refresh (0.5-0.7 ms at 10 m elements, 20 a second) is not on the path
        from an input to its first output (issue 11, latency). True if it refreshed."""
        st = self._st
        if not self._refresh_due():
            return False
        self._refresh(st.d, st.v)  # not positive definite: advance() refreshes again
        st.slow_steps = 0
        return True

    def _refresh_due(self) -> bool:
        st = self._st
        return st.t_s - st.last_refresh_t_s >= self.cfg.numerics.refresh_interval_s or (
            st.slow_steps > 0
        )

    def advance(self, inputs: StepInputs | None = None) -> StepOutputs:
        """Advance one output period with ``inputs`` (None fields: embedded config values).

        Controller inputs are reconstructed between calls (model/inputs.py). A time step that
        does not converge is re-solved subdivided (``_subdivided_step``); only when that fails
        too does SolverError escape, naming the state. The steps run in the compiled loop
        (stepping.run_steps) up to one that needs the Python path (a matrix refresh, a
        fallback), which ``_python_step`` does; then the loop goes on."""
        st = self._st
        n_sub = self.steps_per_output
        plan = self._plan(inputs)
        self._set_kinematics(plan)
        ns = self._ns
        ns[stp.N_IT_MAX] = 0
        ns[stp.N_IT_SUM] = 0
        ns[stp.N_HIT] = 0
        ns[stp.N_BLK_HIT] = 0
        self._fs[stp.F_CUT : stp.F_WOB_INT + 1] = 0.0
        limited_block = self._block_command(inputs)
        subdivided = 0
        k = 0
        while k < n_sub:
            if self.compiled_steps and not self._refresh_due():
                k = self._run_steps(k)
                if k == n_sub:
                    break
            subdivided += self._python_step(k, n_sub)
            k += 1
        kin = self._kin  # the last step's (either path leaves it there)
        sh = st.shaper
        for f, name in enumerate(INPUT_FIELDS):
            if plan is None or name not in plan.rate:  # embedded: follow it
                sh.value[name] = float(kin[f, 0])
                sh.rate[name] = float(kin[f, 1])
        limited = (0 if plan is None else plan.limited) + limited_block
        if limited_block:
            sh.limited_total += limited_block
        if ns[stp.N_BLK_HIT] != 0:
            end = dwk.end_name(int(ns[stp.N_BLK_HIT]))
            lo, hi = self._drawworks.lower_m, self._drawworks.upper_m
            ip.warn_once(
                sh,
                f"drawworks:{end}_end",
                f"block at the {end} end of its travel ({hi if end == 'upper' else lo:g} m of "
                f"drawworks.travel_range_m [{lo:g}, {hi:g}]) at t = {st.t_s:.3f} s with the "
                f"command {st.block_command_m_s:g} m/s pushing on: the drawworks holds it there "
                "(as a crown / floor saver does)",
            )
        iters_mean = int(ns[stp.N_IT_SUM]) / n_sub
        return self._outputs(
            kin, int(ns[stp.N_IT_MAX]), iters_mean, bool(ns[stp.N_HIT]), limited, subdivided
        )

    def _python_step(self, k: int, n_sub: int) -> int:
        """Time step ``k`` of the period in Python: the matrix refresh when it is due, the
        stick/slip solve (``_solve_step``: the refresh at the accepted state and the re-solve
        when an attempt fails), the subdivision when that fails too, the acceptance. Returns
        1 if the step was subdivided, else 0. stepping.run_steps does the same steps that need
        no refresh and no fallback, to the bit."""
        st = self._st
        dt = self.dt_s
        ns = self._ns
        t1 = st.t_s + dt
        kin = self._kin_at(t1, self._kin)  # where run_steps leaves it too
        if self._dw_on:
            self._block_kinematics(kin)
        om0 = self._last_om
        om1 = float(kin[stp.IN_ROTARY, 0])
        top_angle = st.top_angle_rad + 0.5 * dt * (om0 + om1)
        self._fill_step_values(self._work["s"], t1, kin)
        good = True
        if self._refresh_due():
            good = self._refresh(st.d, st.v)
            st.slow_steps = 0
        n_it = -1
        if good:
            n_it = self._solve_step(
                t1, kin, top_angle, om1, (om1 - om0) / dt, exact_end=k == n_sub - 1
            )
            if n_it >= 0 and self._status[0] == 0.0:  # top or bit not finite
                n_it = -1
        split = n_it < 0
        if split:
            n_it, top_angle = self._subdivided_step(t1, om0)
        elif n_it > stp.SLOW_STEP_CORRECTIONS:
            st.slow_steps += 1
        ns[stp.N_IT_MAX] = max(int(ns[stp.N_IT_MAX]), n_it)
        ns[stp.N_IT_SUM] += n_it
        # accept (after a subdivided step the increment stays zero: _subdivided_step)
        if not split:  # the accepted attempt's correction (newton.attempt)
            st.increment, self._increment1 = self._increment1, st.increment
        st.d, self._d1 = self._d1, st.d
        st.v, self._v1 = self._v1, st.v
        st.a, self._a1 = self._a1, st.a
        st.t_s = t1
        st.step += 1
        st.top_angle_rad = top_angle
        self._last_om = om1
        if self._pi_mode:
            st.pi_integral = float(self._work["diag"][it.D_PI_INT])
        if self._work["diag"][it.D_HIT] != 0.0:
            ns[stp.N_HIT] = 1
        if self._dw_on:  # the block's step, as run_steps keeps it
            _, _, _, st.block_position_m, st.block_velocity_m_s, hit = self._blk_step
            if hit != dwk.AT_NO_END:
                ns[stp.N_BLK_HIT] = hit
        if self._pen_on:  # the cut of the accepted step (stepping.advance_rock)
            fs = self._fs
            fs[stp.F_DRILLED] = st.drilled_m
            stp.advance_rock(fs, st.d, st.v, self._idx, self._p, st.stick, st.bit_dir)
            st.drilled_m = float(fs[stp.F_DRILLED])
        return int(split)

    def _run_steps(self, k0: int, max_it: int | None = None) -> int:
        """Steps ``k0`` .. of the period in the compiled loop (stepping.run_steps); returns
        the index of the first step it left to ``_python_step`` (``steps_per_output``: none).
        ``max_it``: the Newton iteration bound (default numerics.max_newton_iterations)."""
        st = self._st
        fs, ns = self._fs, self._ns
        # F_T .. F_LAST_REFRESH and N_STICK .. N_SWAPS, in their order
        fs[: stp.F_LAST_REFRESH + 1] = (
            st.t_s, st.top_angle_rad, self._last_om, st.bit_dir, st.pi_integral,
            st.last_refresh_t_s,
        )  # fmt: skip
        ns[: stp.N_SWAPS + 1] = (1 if st.stick else 0, st.slow_steps, st.step, 0)
        fs[stp.F_DRILLED : stp.F_BLK_CMD + 1] = (
            st.drilled_m, st.block_position_m, st.block_velocity_m_s, st.block_command_m_s,
        )  # fmt: skip
        k = stp.run_steps(
            k0, self.steps_per_output, st.d, st.v, st.a, self._d1, self._v1, self._a1,
            st.increment, self._increment1, st.damp_band, st.factor, st.stick_column,
            st.slip_sigma, self._c1, self._c2,
            self.cfg.numerics.max_newton_iterations if max_it is None else max_it,
            *self._loop_args,
        )  # fmt: skip
        if ns[stp.N_SWAPS] % 2:  # the loop swapped state and trial arrays an odd number of times
            st.d, self._d1 = self._d1, st.d
            st.v, self._v1 = self._v1, st.v
            st.a, self._a1 = self._a1, st.a
            st.increment, self._increment1 = self._increment1, st.increment
        t, angle, om, bit_dir, pi_int = fs[: stp.F_LAST_REFRESH].tolist()
        st.t_s, st.top_angle_rad, self._last_om, st.bit_dir, st.pi_integral = (
            t, angle, om, bit_dir, pi_int,
        )  # fmt: skip
        stick, slow, step = ns[: stp.N_SWAPS].tolist()
        st.stick, st.slow_steps, st.step = stick != 0, slow, step
        st.drilled_m, st.block_position_m, st.block_velocity_m_s = fs[
            stp.F_DRILLED : stp.F_BLK_V + 1
        ].tolist()
        return k

    def _outputs(
        self, kin, iters_max: int, iters_mean: float, hit: bool, limited: int, subdivided: int
    ) -> StepOutputs:
        st = self._st
        sys_ = self.system
        diag = self._work["diag"]
        d, v = st.d, st.v
        bth, tth, tw = sys_.bit_th, sys_.top_th, sys_.top_w
        wob = float(diag[it.D_WOB])
        bit_torque = -float(self._react[2]) if st.stick else float(diag[it.D_TBIT])
        top_tension = (
            float(diag[it.D_FCOMP]) if self.cfg.compensator.enabled else -float(self._react[0])
        )
        top_torque = float(diag[it.D_TMOTOR]) if self._pi_mode else float(self._react[1])
        mid = sys_.mid_seawater_node
        mon = sys_.monitor_node
        # the compensator frame: platform heave and block travel (z down)
        w_plat = -float(kin[stp.IN_HEAVE, 0]) - float(kin[stp.IN_BLOCK, 0])
        finite, r_max, j = _scan_state(d, self._hole_u)
        if not finite:
            raise SolverError(
                f"non-finite state at t = {st.t_s:.4f} s; {self._state_text()}", st.t_s
            )
        speed = float(v[bth])
        z_max = float(sys_.mesh.node_z_m[self._hole_nodes[j]]) if j >= 0 else 0.0
        stroke = float(d[tw] - w_plat)
        lim = self._limits.plausible_stroke_m
        if self.cfg.compensator.enabled and abs(stroke) > lim:
            ip.warn_once(
                st.shaper,
                "validity:stroke",
                f"compensator stroke {stroke:.3g} m at t = {st.t_s:.3f} s is beyond the "
                f"+/-{lim:g} m of a real compensator (inputs.plausible_stroke_m): outside the "
                "validity of the passive compensator model (configure "
                "compensator.stroke_limits_m for end stops)",
            )
        if top_tension < 0.0:
            ip.warn_once(
                st.shaper,
                "validity:tension",
                f"top tension {top_tension:.4g} N < 0 at t = {st.t_s:.3f} s: the rig pushes the "
                "string down, which a hook cannot do; the string buckles in the sea, outside "
                "the validity of the model (moderate rotations, no riser)",
            )
        fs = self._fs
        period = self.output_period_s
        cut = float(fs[stp.F_CUT])
        angle = float(fs[stp.F_CUT_ANGLE])
        br = self.cfg.bit_rock
        mse = 0.0
        if cut > 0.0:
            mse = mechanical_specific_energy(
                float(fs[stp.F_WOB_INT]) / period, float(fs[stp.F_BIT_WORK]), cut, br.bit_radius_m
            )
        # the rock surface z_r = w_b0 - W_b0 / k_c + drilled (A30, bitrock.py), from the floor
        rock = float(self._p[it.P_WB0]) + st.drilled_m - br.wob_static_n / br.rock_stiffness_n_m
        return StepOutputs(
            t_s=st.t_s,
            wob_n=wob,
            bit_torque_nm=bit_torque,
            bit_angle_rad=float(d[bth]),
            bit_speed_rad_s=speed,
            bit_twist_rad=float(d[bth] - d[tth]),
            top_tension_n=top_tension,
            top_torque_nm=top_torque,
            top_displacement_m=float(d[tw] - self.static.d[tw]),
            stroke_m=stroke,
            heave_m=float(kin[stp.IN_HEAVE, 0]),
            drift_x_m=float(kin[stp.IN_DRIFT_X, 0]),
            drift_y_m=float(kin[stp.IN_DRIFT_Y, 0]),
            rotary_speed_cmd_rad_s=float(kin[stp.IN_ROTARY, 0]),
            compensator_force_cmd_n=float(kin[stp.IN_FORCE, 0]),
            rotary_speed_rad_s=float(v[tth]),
            lateral_z_m=self._sea_z.copy(),
            lateral_u_m=d[self._sea_u],  # fancy indexing: a copy
            lateral_v_m=d[self._sea_v],
            mid_seawater_u_m=float(d[DOF_PER_NODE * mid]),
            mid_seawater_v_m=float(d[DOF_PER_NODE * mid + 2]),
            mid_seawater_u_speed_m_s=float(v[DOF_PER_NODE * mid]),
            monitor_speed_rad_s=float(v[DOF_PER_NODE * mon + TH]),
            monitor_twist_rad=float(d[DOF_PER_NODE * mon + TH] - d[tth]),
            contact_nodes=int(diag[it.D_NCONTACT]),
            contact_force_max_n=float(diag[it.D_FNMAX]),
            wall_torque_nm=float(diag[it.D_TWALL]),
            hole_lateral_max_m=r_max,
            hole_lateral_max_depth_m=z_max,
            rop_m_s=cut / period,
            depth_of_cut_m=2.0 * math.pi * cut / angle if angle > 0.0 else 0.0,
            mse_pa=mse,
            bit_depth_m=self._bit_z_m + float(d[sys_.bit_w]),
            hole_depth_m=self._bit_z_m + rock,
            block_position_m=float(st.block_position_m),
            block_velocity_m_s=float(st.block_velocity_m_s),
            block_velocity_cmd_m_s=float(st.block_command_m_s),
            block_end_stop=bool(self._ns[stp.N_BLK_HIT] != 0),
            stick=bool(st.stick),
            bounce=wob <= 0.0,
            reverse=(not st.stick) and speed < -self.cfg.bit_rock.stick_velocity_rad_s,
            stroke_limit_hit=hit,
            newton_iterations_max=int(iters_max),
            newton_iterations_mean=float(iters_mean),
            steps=self.steps_per_output,
            inputs_limited=int(limited),
            inputs_limited_total=int(st.shaper.limited_total),
            step_subdivisions=int(subdivided),
            warnings=tuple(st.shaper.warned),
        )

    # ------------------------------------------------------------------ state
    def save_state(self) -> _State:
        """A deep copy of the evolving state (picklable). It includes what the next matrix
        refresh reads (the last residual's load slopes) and the measured Newton contraction
        rate, so that a restored run repeats the original bit for bit."""
        snap = copy.deepcopy(self._st)
        snap.extras = {
            "last_om": self._last_om,
            "diag": self._work["diag"].copy(),
            "knode": self._work["knode"].copy(),
            "react": self._react.copy(),
            "rho": float(self._rho[0]),
        }
        return snap

    def restore_state(self, state: _State) -> None:
        """Continue from a state saved by ``save_state`` (bit-exact)."""
        self._st = copy.deepcopy(state)
        ex = self._st.extras
        self._last_om = ex["last_om"]
        self._work["diag"][:] = ex["diag"]
        self._work["knode"][:] = ex["knode"]
        self._react[:] = ex["react"]
        self._rho[0] = ex["rho"]

    # ------------------------------------------------------------------ whole-string view
    def string_profile(self) -> dict[str, np.ndarray | float]:
        """The whole string now (read-only; for 3-D views): model frame, z down from the rig floor.

        Keys: ``t_s``; per node ``node_z_m`` (undeformed depth), ``u_m``, ``v_m`` (lateral
        displacement), ``w_m`` (axial displacement, down positive, from the unstretched string:
        the node is at depth ``node_z_m + w_m``), ``in_hole`` (below the mudline, where eq 44
        applies), ``contact`` (touching the wall: |(u, v)| beyond the clearance, eq 44); per
        element ``axial_force_n`` (tension positive): the axial part of dV/dw' of the corrected
        energy, N = EA (a + xi (3/2 a^2 + c_ax m/2)) with a = w', m the element mean of
        u'^2 + v'^2 (MODEL_NOTES.md §3, element.py), the small EI terms left out.
        """
        # Local imports: this view only reads the state and the set-up arrays.
        from .element import EL_EA, EL_L
        from .mesh import DU, DV, U, V, W
        from .system import N_CLEAR, N_HOLE

        sys_ = self.system
        d = self._st.d
        nodes = d.reshape(-1, DOF_PER_NODE)
        length = sys_.elem[:, EL_L]
        a = (nodes[1:, W] - nodes[:-1, W]) / length
        m = np.zeros_like(length)
        for s_g, w_g in zip(GAUSS_S, GAUSS_W, strict=True):
            # first z-derivatives of the cubic Hermite functions of eq 27 at s = z/l
            dn = ((6 * s_g * s_g - 6 * s_g) / length, 1 - 4 * s_g + 3 * s_g * s_g)
            dn = (*dn, -dn[0], 3 * s_g * s_g - 2 * s_g)
            for lat, slope in ((U, DU), (V, DV)):
                p = (
                    dn[0] * nodes[:-1, lat]
                    + dn[1] * nodes[:-1, slope]
                    + dn[2] * nodes[1:, lat]
                    + dn[3] * nodes[1:, slope]
                )
                m += w_g * p * p
        xi, c_ax = float(sys_.flags[0]), float(sys_.flags[1])
        in_hole = sys_.node[:, N_HOLE] != 0.0
        radial = np.hypot(nodes[:, U], nodes[:, V])
        return {
            "t_s": float(self._st.t_s),
            "node_z_m": sys_.mesh.node_z_m.copy(),
            "u_m": nodes[:, U].copy(),
            "v_m": nodes[:, V].copy(),
            "w_m": nodes[:, W].copy(),
            "in_hole": in_hole,
            "contact": in_hole & (radial > sys_.node[:, N_CLEAR]),
            "axial_force_n": sys_.elem[:, EL_EA] * (a + xi * (1.5 * a * a + 0.5 * c_ax * m)),
        }


@njit
def _scan_state(d, hole_u):
    """(every entry of ``d`` finite, the largest radial displacement hypot(u, v) over the nodes
    whose u DOF is ``hole_u[k]``, its index k; -1 when there is none or ``d`` is not finite)."""
    zero = 0.0  # stays 0 unless an entry is inf or nan (a sum the compiler vectorises)
    for i in range(d.shape[0]):
        zero += d[i] * 0.0
    if zero != 0.0 or not math.isfinite(zero):
        return False, 0.0, -1
    r_max = 0.0
    k_max = -1
    for k in range(hole_u.shape[0]):
        r = math.hypot(d[hole_u[k]], d[hole_u[k] + 2])
        if k_max < 0 or r > r_max:
            r_max = r
            k_max = k
    return True, r_max, k_max
