"""The outputs of an output period and the model's validity warnings.

:class:`OutputCollector` reads the accepted state at a period's end into a
:class:`~.types.StepOutputs` (docs/architecture.md "Model stepping API": model frame, z down),
checks that state for finiteness (a non-finite state raises SolverError, naming it) and warns,
once a run, where the state leaves the validity of the model: a compensator stroke beyond a real
compensator's, an end stop hit (with the stroke speed), a negative top tension (a hook cannot
push), a slope beyond the moderate rotations of the formulation (model/envelope.py).
:meth:`OutputCollector.state_text` describes the state for those errors and for the solver's
(simulator.py).

Drilling (issue 19, docs/model.md "Drilling ahead"): the period's ROP, depth of cut and Teale's
MSE from the sums the steps left in the loop's float array (stepping ``F_CUT`` ..
``F_WOB_INT``), the bit and hole depths from the rig floor, the block's state; the compensator
stroke is measured from the block (the compensator frame: heave plus block travel).
"""

from __future__ import annotations

import math

import numpy as np

from . import drawworks as dwk
from . import inputs as ip
from . import integrator as it
from . import stepping as stp
from ._jit import njit
from .bitrock import mechanical_specific_energy
from .envelope import SLOPE_LIMIT_RAD
from .mesh import DOF_PER_NODE, DU, DV, TH
from .system import N_HOLE, StringSystem
from .types import INPUT_FIELDS, SolverError, StepOutputs


class OutputCollector:
    """The per-period outputs of one simulator: its set-up arrays and the arrays the kernels
    write the period's diagnostics into (``work["diag"]``, ``react``: filled in place, never
    replaced), with the output index arrays built once."""

    def __init__(
        self,
        system: StringSystem,
        work: dict[str, np.ndarray],
        react: np.ndarray,
        static_d: np.ndarray,
        limits: ip.InputLimits,
        steps_per_output: int,
        loop: tuple[np.ndarray, np.ndarray, np.ndarray],
        period_s: float,
    ) -> None:
        """``loop``: the compiled loop's float and integer arrays and the residual's parameter
        vector (stepping ``fs``, ``ns``, integrator ``p``: read at each period's end)."""
        cfg = system.cfg
        self._system = system
        self._work = work
        self._react = react
        self._static_d = static_d
        self._limits = limits
        self._steps = steps_per_output
        self._compensator = cfg.compensator.enabled
        self._pi_mode = cfg.top_drive.mode == "pi"
        self._stick_velocity = cfg.bit_rock.stick_velocity_rad_s
        self._hole_nodes = np.nonzero(system.node[:, N_HOLE] != 0.0)[0]
        self._hole_u = DOF_PER_NODE * self._hole_nodes
        self._sea_u = DOF_PER_NODE * system.seawater_nodes
        self._sea_v = self._sea_u + 2
        self._sea_z = system.mesh.node_z_m[system.seawater_nodes]
        self._fs, self._ns, self._p = loop
        self._drawworks = dwk.DrawworksLimits.from_config(cfg)
        self._period_s = period_s
        br = cfg.bit_rock
        self._bit_radius_m = br.bit_radius_m
        self._rock_offset_m = br.wob_static_n / br.rock_stiffness_n_m  # W_b0 / k_c (A30)
        self._bit_z_m = float(system.mesh.node_z_m[system.bit_w // DOF_PER_NODE])
        self._hole0_m: float | None = None  # at the first period (w_b0 is known by then)
        self._pen_on = br.penetration.model == "detournay"

    def state_text(self, st) -> str:
        """The state ``st`` (the simulator's) in words: bit, WOB, top, stroke, applied inputs."""
        sys_ = self._system
        diag = self._work["diag"]
        sh = st.shaper
        inputs = ", ".join(f"{k} {sh.value[k]:.6g}" for k in INPUT_FIELDS)
        top = f"top w {st.d[sys_.top_w]:.6g} m"
        if self._compensator:  # stroke z down from the platform and block (of the step)
            stroke = st.d[sys_.top_w] - self._work["s"][it.S_WPLAT]
            top += f", stroke {stroke:.4g} m, top tension {diag[it.D_FCOMP]:.4g} N"
        return (
            f"state at t = {st.t_s:.4f} s: bit {'stuck' if st.stick else 'slipping'}, bit "
            f"speed {st.v[sys_.bit_th]:.4g} rad/s, WOB {diag[it.D_WOB]:.6g} N, {top}, "
            f"applied inputs: {inputs}"
        )

    def collect(
        self,
        st,
        kin: np.ndarray,
        iters_max: int,
        iters_mean: float,
        hit: bool,
        limited: int,
        subdivided: int,
    ) -> StepOutputs:
        """The outputs at the end of the period just stepped: ``st`` the simulator's accepted
        state, ``kin`` the last step's input kinematics, then the period's Newton iterations
        (largest, mean), end stop hit, inputs limited and steps subdivided."""
        sys_ = self._system
        diag = self._work["diag"]
        react = self._react
        d, v = st.d, st.v
        bth, tth, tw = sys_.bit_th, sys_.top_th, sys_.top_w
        wob = float(diag[it.D_WOB])
        bit_torque = -float(react[2]) if st.stick else float(diag[it.D_TBIT])
        top_tension = float(diag[it.D_FCOMP]) if self._compensator else -float(react[0])
        top_torque = float(diag[it.D_TMOTOR]) if self._pi_mode else float(react[1])
        mid = sys_.mid_seawater_node
        mon = sys_.monitor_node
        # the compensator frame: platform heave and block travel (z down)
        w_plat = -float(kin[stp.IN_HEAVE, 0]) - float(kin[stp.IN_BLOCK, 0])
        finite, r_max, j, slope_sq = _scan_state(d, self._hole_u)
        if not finite:
            raise SolverError(
                f"non-finite state at t = {st.t_s:.4f} s; {self.state_text(st)}",
                st.t_s,
                physical="the state became non-finite",
                advice="restore the last snapshot (~/restore) or reset (~/reset)",
            )
        speed = float(v[bth])
        z_max = float(sys_.mesh.node_z_m[self._hole_nodes[j]]) if j >= 0 else 0.0
        stroke = float(d[tw] - w_plat)
        lim = self._limits.plausible_stroke_m
        if self._compensator and abs(stroke) > lim:
            ip.warn_once(
                st.shaper,
                "validity:stroke",
                f"compensator stroke {stroke:.3g} m at t = {st.t_s:.3f} s is beyond the "
                f"+/-{lim:g} m of a real compensator (inputs.plausible_stroke_m): outside the "
                "validity of the passive compensator model (configure "
                "compensator.stroke_limits_m for end stops)",
            )
        if hit and self._compensator:
            # stroke rate, z down, in the compensator frame (heave plus block travel)
            rate = float(v[tw] + kin[stp.IN_HEAVE, 1] + kin[stp.IN_BLOCK, 1])
            ip.warn_once(
                st.shaper,
                "validity:end_stop",
                f"the compensator hit an end stop at t = {st.t_s:.3f} s: stroke {stroke:.3g} m, "
                f"moving at {rate:.3g} m/s (compensator.stroke_limits_m); the stop "
                f"(compensator.end_stop_stiffness_n_m) takes the load: top tension "
                f"{top_tension / 1e3:.0f} kN",
            )
        block_hit = int(self._ns[stp.N_BLK_HIT])
        if block_hit != dwk.AT_NO_END:  # once per end and run
            ip.warn_once(
                st.shaper,
                f"drawworks:{dwk.end_name(block_hit)}_end",
                dwk.end_warning(self._drawworks, block_hit, st.t_s, st.block_command_m_s),
            )
        if top_tension < 0.0:
            ip.warn_once(
                st.shaper,
                "validity:tension",
                f"top tension {top_tension:.4g} N < 0 at t = {st.t_s:.3f} s: the rig pushes the "
                "string down, which a hook cannot do; the string buckles in the sea, outside "
                "the validity of the model (moderate rotations, no riser)",
            )
        # the numpy scan only where _scan_state's largest u'^2 + v'^2 may be beyond the limit
        if slope_sq > SLOPE_SCAN_SQ and "validity:slope" not in st.shaper.warned_keys:
            slope = np.hypot(d[DU::DOF_PER_NODE], d[DV::DOF_PER_NODE])
            j_s = int(np.argmax(slope))
            if slope[j_s] > SLOPE_LIMIT_RAD:  # model/envelope.py: moderate rotations
                ip.warn_once(
                    st.shaper,
                    "validity:slope",
                    f"the string at {sys_.mesh.node_z_m[j_s]:.0f} m leans {slope[j_s]:.3g} rad "
                    f"({math.degrees(slope[j_s]):.0f} deg) at t = {st.t_s:.3f} s, beyond the "
                    f"{SLOPE_LIMIT_RAD:g} rad of moderate rotations the model is made for "
                    "(eq 12; docs/model.md 'Large slopes at the top'): its outputs there are "
                    "indicative; move the vessel back over the well, more slowly",
                )
        cut = angle = mse = 0.0
        if self._pen_on:  # the period's sums of stepping.advance_rock
            cut, angle, work, wob_int = self._fs[stp.F_CUT : stp.F_WOB_INT + 1].tolist()
            if cut > 0.0:
                mse = mechanical_specific_energy(
                    wob_int / self._period_s, work, cut, self._bit_radius_m
                )
        if self._hole0_m is None:  # the rock surface z_r = w_b0 - W_b0 / k_c (A30, bitrock.py)
            self._hole0_m = self._bit_z_m + float(self._p[it.P_WB0]) - self._rock_offset_m
        return StepOutputs(
            t_s=st.t_s,
            wob_n=wob,
            bit_torque_nm=bit_torque,
            bit_angle_rad=float(d[bth]),
            bit_speed_rad_s=speed,
            bit_twist_rad=float(d[bth] - d[tth]),
            top_tension_n=top_tension,
            top_torque_nm=top_torque,
            top_displacement_m=float(d[tw] - self._static_d[tw]),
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
            rop_m_s=cut / self._period_s,
            depth_of_cut_m=2.0 * math.pi * cut / angle if angle > 0.0 else 0.0,
            mse_pa=mse,
            bit_depth_m=self._bit_z_m + float(d[sys_.bit_w]),
            hole_depth_m=self._hole0_m + st.drilled_m,
            block_position_m=float(st.block_position_m),
            block_velocity_m_s=float(st.block_velocity_m_s),
            block_velocity_cmd_m_s=float(st.block_command_m_s),
            block_end_stop=block_hit != dwk.AT_NO_END,
            stick=bool(st.stick),
            bounce=wob <= 0.0,
            reverse=(not st.stick) and speed < -self._stick_velocity,
            stroke_limit_hit=hit,
            newton_iterations_max=int(iters_max),
            newton_iterations_mean=float(iters_mean),
            steps=self._steps,
            inputs_limited=int(limited),
            inputs_limited_total=int(st.shaper.limited_total),
            step_subdivisions=int(subdivided),
            warnings=tuple(st.shaper.warned),
        )


# collect's slope warning scans the state with numpy only where the largest squared slope is
# above this (the limit's square less a margin far beyond rounding: the warning's own test
# decides, as before)
SLOPE_SCAN_SQ = (0.99 * SLOPE_LIMIT_RAD) ** 2


@njit
def _scan_state(d, hole_u):
    """(every entry of ``d`` finite, the largest radial displacement hypot(u, v) over the nodes
    whose u DOF is ``hole_u[k]``, its index k; -1 when there is none or ``d`` is not finite;
    the largest squared slope u'^2 + v'^2 over all nodes)."""
    zero = 0.0  # stays 0 unless an entry is inf or nan (a sum the compiler vectorises)
    for i in range(d.shape[0]):
        zero += d[i] * 0.0
    if zero != 0.0 or not math.isfinite(zero):
        return False, 0.0, -1, 0.0
    slope_sq = 0.0
    for i in range(DU, d.shape[0] - (DV - DU), DOF_PER_NODE):
        q = d[i] * d[i] + d[i + DV - DU] * d[i + DV - DU]
        if q > slope_sq:
            slope_sq = q
    r_max = 0.0
    k_max = -1
    for k in range(hole_u.shape[0]):
        r = math.hypot(d[hole_u[k]], d[hole_u[k] + 2])
        if k_max < 0 or r > r_max:
            r_max = r
            k_max = k
    return True, r_max, k_max, slope_sq
