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

Here are the parts that share the state and the arrays the compiled period loop swaps
(stepping.run_steps): the Newton-matrix refresh, the stick/slip solve of a step and its fallback
ladder (refresh at the accepted state, subdivision), the period driver (``advance``, the compiled
loop and the Python path) and the snapshot (``save_state`` / ``restore_state``). Built once
around them: the public types (types.py), the kernels' parameters (parameters.py), the input path
(input_path.py), the outputs and validity warnings (outputs.py) and the 3-D profile (profile.py).
Drilling (issue 19): the block moves a time step at a time (stepping.block_kinematics), the
rock surface advances after each accepted step (stepping.advance_rock), in both paths alike.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from . import drawworks as dwk
from . import envelope
from . import inputs as ip
from . import integrator as it
from . import newton as nw
from . import stepping as stp
from ._jit import HAVE_NUMBA
from .banded import (
    band_cholesky,
    band_solve,
    constrain_band,
    mass_diagonals,
    new_band,
    new_band_rows,
)
from .bitrock import karnopp_switch, slip_torque
from .blas import one_blas_thread
from .damping import DampingModel, build_damping
from .element import GAUSS_S, GAUSS_W, tangent_band
from .input_path import InputPath
from .integrator import newmark_coefficients
from .mesh import DOF_PER_NODE, TH
from .outputs import OutputCollector
from .parameters import (
    axial_stiffness_n_m,
    build_parameters,
    free_masks,
    loop_parameters,
    newton_force_tolerance_n,
    prescribed_dofs,
    top_dofs,
)
from .profile import string_profile
from .state import _State
from .statics import solve_static
from .system import build_system
from .types import ModelInfo, SolverError, StepInputs, StepOutputs


class Simulator:
    """Coupled ALT finite-element drill-string, advanced one output period at a time."""

    def __init__(self, cfg) -> None:
        # the set-up's linear algebra on one BLAS thread: faster, and the same bits on every
        # machine (blas.py)
        with one_blas_thread():
            self._build(cfg)

    def _build(self, cfg) -> None:
        self.cfg = cfg
        num = cfg.numerics
        self.dt_s = float(num.dt_s)
        self.steps_per_output = max(1, round(num.output_period_s / num.dt_s))
        self.output_period_s = self.steps_per_output * self.dt_s
        _, self._c1, self._c2 = newmark_coefficients(self.dt_s, num.newmark_gamma)
        self.system = sys_ = build_system(cfg)
        # the kernels' parameters (parameters.py)
        self._p, self._idx = build_parameters(sys_)
        n = sys_.n_dofs
        self._pi_mode = cfg.top_drive.mode == "pi"
        self._presc = prescribed_dofs(sys_)
        self._free, self._free_stick = free_masks(sys_, self._presc)
        self._tol_force = newton_force_tolerance_n(sys_)
        self._limits = ip.InputLimits.from_config(cfg)
        self.input_limits = self._limits  # public: the ROS boundary may check with the same
        self.string_stiffness_n_m = axial_stiffness_n_m(sys_)
        # The inputs' path (input_path.py): the embedded one and the period's, whose arrays
        # ``_kin_mode`` and ``_kin_par`` the compiled stepping loop reads.
        self._path = path = InputPath(
            cfg, self._limits, self.output_period_s, sys_.k_gas_n_m, self.string_stiffness_n_m
        )

        # Static state (eq 46). Top: platform offset S(0), no heave, no twist.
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
        self._top_dofs, self._top_mask = top_dofs(sys_)
        self._top = np.zeros((3, nw.N_TOP))
        self._fixed = np.asarray(sys_.lateral_fixed, dtype=np.int64)
        # The period's input path (stepping.input_kinematics, set by InputPath.set_period) and
        # the state the compiled stepping loop reads and writes (stepping.run_steps,
        # _run_steps). ``compiled_steps`` False runs every step through the Python path instead
        # (the same bits, tests/test_model_speed.py; for tests and debugging).
        self._kin_mode, self._kin_par = path.mode, path.par
        self._kin = np.zeros((stp.N_IN, 3))
        self._fs, self._ns = loop_parameters(sys_, self.dt_s)
        # drilling (issue 19): the penetration law and the drawworks, each skipped when off
        self._pen_on = self._fs[stp.F_PEN_ON] != 0.0
        self._drawworks = dw = path.drawworks
        self._dw_on = dw.enabled
        self._blk_step = (0.0, 0.0, 0.0, 0.0, 0.0, 0)  # the step's x0, v0, acc, x1, v1, hit
        self._drilling = self._pen_on or self._dw_on  # drilling state to carry in the loop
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
        # the per-period outputs and validity warnings (outputs.py)
        self._out = OutputCollector(
            sys_,
            self._work,
            self._react,
            self.static.d,
            self._limits,
            self.steps_per_output,
            (self._fs, self._ns, self._p),
            self.output_period_s,
        )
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
            block_position_m=dw.initial_position_m,
            block_command_m_s=dw.block_velocity_m_s if dw.enabled else 0.0,
        )
        self._last_om = rotary0
        self._bad_matrix_dof = -1
        self._damped = False  # the damped Newton iteration (_subdivided_step's last rung)
        # the compressive tension stiffening of buckled elements (_refresh; zero between uses)
        self._buckled_band = new_band(n)
        self._buckled_worst = np.zeros(2)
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
        path the steps follow without a controller: input_path.embedded_path)."""
        return self._path.embedded_inputs(t_s)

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
        # column-major as the Newton matrix (new_band): band_cholesky is compiled once
        mb = self.system.mass_band.copy(order="F")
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
        # past its section's buckling load, an element is damped as unstressed (damping.py)
        buckled, worst = self._buckled_band, self._buckled_worst
        if dm.drop_compressed(sys_, d, c1, self._free, st.damp_band, keff, buckled, worst):
            ip.warn_once(
                self._st.shaper,
                "validity:buckling",
                envelope.buckling_warning(sys_, dm, worst, self._st.t_s),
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
    def _kin_at(self, t_s: float, out: np.ndarray | None = None) -> np.ndarray:
        """(value, rate, acceleration) of every input (rows in the order of INPUT_FIELDS) at
        ``t_s`` on the period's path (``InputPath.set_period``), into ``out`` or a new array."""
        kin = np.empty((stp.N_IN, 3)) if out is None else out
        stp.input_kinematics(t_s, self._kin_mode, self._kin_par, kin)
        return kin

    def _fill_step_values(self, s: np.ndarray, t1: float, kin: np.ndarray) -> None:
        st = self._st
        stp.step_values(s, t1, kin, st.pi_integral, st.stick, st.bit_dir, st.drilled_m)

    def _prescribed_top(
        self, kin: np.ndarray, top_angle: float, top_speed: float, top_acc: float
    ) -> None:
        """The prescribed top motion of the step into ``self._top`` (stepping.prescribed_top)."""
        stp.prescribed_top(kin, top_angle, top_speed, top_acc, self._top)

    def _attempt(self, stick: bool, exact_end: bool, extrapolate: bool = True) -> int:
        """One attempt at the step (newton.attempt: predict, iterate to convergence, the
        correction for the next step's predictor into ``_increment1``, the finite check into
        ``_status``); returns the number of corrections or -1 (``_damped``: backtracking)."""
        return nw.attempt(*self._attempt_args(stick, exact_end, extrapolate), self._damped)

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
            st.d, st.v, st.a, self.dt_s, st.increment if extrapolate else self._no_increment,
            self._fixed, self._top_dofs, self._top_mask, self._top, stick,
            self._d1, self._v1, self._a1, self._mass_m, st.damp_band, self._c_rigid,
            sys_.elem, sys_.flags, GAUSS_S, GAUSS_W, sys_.gravity_load_n, sys_.node, self._p,
            self._idx, w["s"], w["r"], w["diag"], w["knode"], st.factor, w["delta"],
            st.stick_column, st.slip_sigma, self._free_stick if stick else self._free,
            self._c1, self._c2, self._tol_force, self.cfg.numerics.max_newton_iterations,
            exact_end, self._rho, self._react, self.newton_counts, self._increment1,
            self._status,
        )  # fmt: skip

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
        before each level, the finest once more with the damped Newton iteration (newton.iterate
        ``damped``, issue 25: only where the run would otherwise end). Leaves the result in the
        trial arrays (as ``_solve_step`` does) and returns (Newton corrections, top angle at
        t1); raises SolverError naming the state in physical words if that fails too."""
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
        levels = self.cfg.numerics.max_step_subdivision_levels
        for k in range(1, levels + 1 + (levels > 0)):  # the last rung: the finest, damped
            level, self._damped = min(k, levels), k > levels
            m = 2**level
            h = (t1 - t_start) / m
            self._set_dt(h)
            ok = self._refresh_at_state()
            om_prev = om0
            angle = st.top_angle_rad
            for j in range(m if ok else 0):
                tj = t1 if j == m - 1 else t_start + (j + 1) * h
                kin = self._kin_at(tj)
                if self._dw_on:  # the block on its step's path (the step's end on the last)
                    row = dwk.substep_row(self._blk_step, tj - t_start, j == m - 1)
                    kin[stp.IN_BLOCK] = row[0] - self._drawworks.initial_position_m, *row[1:]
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
        self._damped = False
        self._set_dt(dt_full)
        st.slow_steps = 1  # refactorise with the full step before the next one
        st.subdivisions += 1
        if not ok:
            what, advice = self.failure_words()
            raise SolverError(
                f"{what}. {self._divergence_message(t1)}", t1, physical=what, advice=advice
            )
        return total, angle

    def envelope(self) -> list[envelope.Finding]:
        """What the string is doing at the accepted state against the model's limits, most
        severe first (model/envelope.py, ``at_state``: the stepping path's arrays untouched)."""
        return envelope.at_state(
            self.system, self.damping, self._st, self._work, self._mass_m, self._c_rigid,
            self._p, self._idx, self.static.hook_load_n, self._limits,
        )  # fmt: skip

    def failure_words(self) -> tuple[str, str]:
        """(what physically happened, what the user can do) at the accepted state, for a
        SolverError's ``physical`` and ``advice`` (envelope.words)."""
        return envelope.words(self.envelope())

    def _state_text(self) -> str:
        return self._out.state_text(self._st)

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
        path = self._path
        plan = path.plan(inputs, st.shaper, st.t_s)
        path.set_period(plan)
        ns = self._ns
        ns[stp.N_IT_MAX] = 0
        ns[stp.N_IT_SUM] = 0
        ns[stp.N_HIT] = 0
        ns[stp.N_BLK_HIT] = 0
        if self._pen_on:
            self._fs[stp.F_CUT : stp.F_WOB_INT + 1] = 0.0  # the period's cut (advance_rock)
        limited_block = 0
        if self._dw_on or (inputs is not None and inputs.block_velocity_m_s is not None):
            st.block_command_m_s, limited_block = path.block_command(
                inputs, st.shaper, st.block_command_m_s
            )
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
        path.end_period(st.shaper, kin, plan)
        limited = (0 if plan is None else plan.limited) + limited_block
        iters_mean = int(ns[stp.N_IT_SUM]) / n_sub
        return self._out.collect(
            st, kin, int(ns[stp.N_IT_MAX]), iters_mean, bool(ns[stp.N_HIT]), limited, subdivided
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
        if self._dw_on:  # the block's step, kept until accepted (and for substeps)
            blk = (st.block_position_m, st.block_velocity_m_s, st.block_command_m_s)
            self._blk_step = stp.python_block_step(self._fs, kin, *blk)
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
        if self._drilling:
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
        if self._drilling:
            st.drilled_m, st.block_position_m, st.block_velocity_m_s = fs[
                stp.F_DRILLED : stp.F_BLK_V + 1
            ].tolist()
        return k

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
        """The whole string now (read-only; for 3-D views): model frame, z down from the rig
        floor; the keys are those of profile.string_profile."""
        return string_profile(self.system, self._st.d, self._st.t_s)
