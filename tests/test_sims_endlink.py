"""S5 (sims/endlink.py): end-link RNS (Sect. 5, Eqs. 33–39) vs operational space, MuJoCo closed loop.

Facts checked: the RNS w.r.t. the end-link of this robot is the shoulder axis; Eq. 34's rows equal the
fixed-base kinematics; the base force F_B as a Lagrange multiplier equals MuJoCo's interaction force at
the base joint; the QP's joint acceleration equals Eq. 37 (closed form, pseudoinverse, null-space input
from the lower level) to 1e-8, Eq. 38's torque equals the engine's actuated rows and Eq. 39 as printed;
in MuJoCo the hand slides on the surface, pressing the wanted force, under all three controllers.
Closed-loop runs are 0.8–1.5 s of simulated time at 1 kHz (~3–8 s of CPU each).
"""

import mujoco
import numpy as np
import pytest

import rnsqp
from rnsqp import closed_form as cf
from rnsqp.sim.probes import contact_force_world
from rnsqp.sims import endlink as S
from rnsqp.tasks.sliding_contact import Cylinder, Plane

REL = 1e-8
OSF = next(sc for sc in S.SCENARIOS if sc.name == "endlink-osf")


@pytest.fixture(scope="module")
def inner():
    spec = S.PATHS["inner"]
    system = S.scenario_system(spec)
    return spec, system, S.initial_state(system, spec)


def _near_path_states(system, spec, state0, rng, n=4):
    """States near the path's start: small joint offsets along the surface (the hand stays on it), random
    joint rates, times inside the semicircle's sweep (the reference moves, F_ref = 5 N)."""
    out = []
    for k in range(n):
        q = state0.q + rng.uniform(-0.05, 0.05, system.nv)
        out.append(rnsqp.State(q, rng.normal(scale=0.5, size=system.nv), t=S.T_RAMP + 0.4 + 0.5 * k))
    return out


def _controller(system, spec, null_space_input=None):
    ctrl, law = S.make_controller(system, spec, "qp", null_space_input=null_space_input)
    return law, ctrl


def test_the_rns_wrt_the_end_link_is_the_shoulder_axis(inner):
    # The ground link B of endlink-planar has no mass: with A held, a1 moves only B, so M_Am's a1 column is
    # zero and P_Am = e_a1 e_a1^T (what "no null-space motion" means on this robot: a1 does not accelerate).
    spec, system, st = inner
    law, ctrl = _controller(system, spec)
    tm = law.point.terms(ctrl.context(st))
    assert np.abs(tm.M_Am[:, 0]).max() < 1e-14 * np.abs(tm.M_Am).max()  # zero up to round-off
    assert np.linalg.matrix_rank(tm.M_Am) == 3  # the planar rows x, z, ry
    E1 = np.zeros((system.nv, system.nv))
    E1[0, 0] = 1.0
    np.testing.assert_allclose(tm.P_Am, E1, atol=1e-12)


def test_eq34_rows_equal_the_fixed_base_kinematics(inner, rng):
    # Eq. 34 solved for dV_A, with F_B the fixed base's multiplier and F_A the contact wrench, is an identity
    # of the fixed-base dynamics: the end-link task's rows must equal the hand's Jacobian rows (round-off,
    # 1e-10 of the row scale), with no column on the contact force (it enters F_A and F_B and cancels)
    spec, system, st = inner
    law, ctrl = _controller(system, spec)
    for s in _near_path_states(system, spec, st, rng):
        ctx = ctrl.context(s)
        rows = law.point.rows(ctx)
        g = law.contact.geometry(ctx)
        t = np.cross(S.AXIS, g["n"])
        A_kin = t @ g["J"]
        b_kin = t @ (law.point.desired_acceleration(ctx) - g["drift"])
        scale = np.abs(A_kin).max()
        np.testing.assert_allclose(rows.A[0, : system.nv], A_kin, rtol=0, atol=1e-10 * scale)
        assert abs(rows.b[0] - b_kin) <= 1e-10 * (1 + abs(b_kin))
        assert abs(rows.A[0, system.nv]) <= 1e-10 * scale


def test_base_force_multiplier_equals_mujocos_base_joint_force(inner):
    # F_B(x) = M_f[B, θ] ddθ + h_f[B] - J_c,B^T f_c, evaluated at MuJoCo's own acceleration and contact force,
    # must equal the wrench the world exerts on link 1 through joint a1 (MuJoCo's cfrc_int, moved to the
    # origin): B is massless, so it passes F_B on unchanged. Measured 3e-9 relative (MuJoCo's contact normal vs
    # the modelled normal at the sphere centre); 1e-6 is the margin. The contact term is ~40 % of F_B here.
    spec, system, st0 = inner
    law, ctrl = _controller(system, spec)
    m = system.mj_model
    dyn = system.dynamics(st0.q, st0.v)
    n = law.contact.surface.normal(dyn.frame_placement(S.HAND).translation)
    Jn = n @ dyn.frame_jacobian(S.HAND)[:3]
    q = st0.q + np.linalg.pinv(Jn[None])[:, 0] * (-20e-6)  # 20 µm into the surface: MuJoCo's contact carries force
    st = rnsqp.State(q, np.array([0.0, 0.2, -0.3, 0.5]), t=1.0)
    data = system.make_mujoco_data(st)
    data.ctrl[:] = system.torque_to_ctrl(ctrl.step(st).tau)
    mujoco.mj_forward(m, data)
    mujoco.mj_rnePostConstraint(m, data)
    f = contact_force_world(m, data, S.hand_geom(system))
    assert n @ f > 1.0
    A, b = law.point.contact_terms(ctrl.context(st)).base_force_rows()
    F_B = A @ np.r_[data.qacc, n @ f] + b
    b1 = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "link1")
    cfrc = data.cfrc_int[b1]  # [torque; force] about the subtree CoM
    F_mj = np.r_[cfrc[3:], cfrc[:3] + np.cross(data.subtree_com[m.body_rootid[b1]], cfrc[3:])]
    print(f"\nF_B multiplier {np.round(F_B, 5)}\nF_B MuJoCo     {np.round(F_mj, 5)}")
    assert np.linalg.norm(F_B - F_mj) <= 1e-6 * np.linalg.norm(F_mj)
    F_B_no_contact = A[:, : system.nv] @ data.qacc + b
    assert np.linalg.norm(F_B_no_contact - F_mj) > 0.1 * np.linalg.norm(F_mj)


@pytest.mark.parametrize("null_space", ["none", "random"])
def test_qp_equals_eq37_closed_form(inner, rng, null_space):
    # Issue 3's certificate for S5: with nothing binding, the strict-priority QP's ddθ equals Eq. 37
    # (pseudoinverse; F_B by the Lagrange-multiplier method; the null-space input ddθ_a of the lower level,
    # zero or random) to 1e-8 relative (measured ~1e-12: the QP is exact to 1e-15, the closed form's solve for
    # (α, F_B) carries the round-off). Eq. 38's torque equals the engine's actuated rows, and Eq. 39 as printed
    # equals Eq. 38 when ddθ_a = 0.
    spec, system, st = inner
    a = rng.normal(scale=5.0, size=system.nv) if null_space == "random" else None
    law, ctrl = _controller(system, spec, null_space_input=a)
    worst = 0.0
    for s in _near_path_states(system, spec, st, rng):
        cmd = ctrl.step(s)
        assert not cmd.binding and [lv.status for lv in cmd.levels] == ["ok", "ok"]
        worst = max(worst, cmd.closed_form_diff)
        sol = law.last
        assert sol.residual < 1e-9 * (1 + np.abs(sol.ddtheta).max())
        tau38 = np.zeros(system.nv)
        tau38[system.actuated], tau38[system.unactuated] = sol.tau, sol.tau_passive
        # the engine's actuated rows at the law's accelerations: the law's own torques differ by cmd.law_torque_gap
        assert cmd.law_torque_gap < 1e-9
        assert abs(tau38[3]) < 1e-9 * (1 + np.abs(tau38).max())  # the passive joint takes no torque
        if a is None:
            tm = law.point.terms(ctrl.context(s))
            tau39 = cf.eq39_nominal_torque(tm.M_Am, tm.M_A, tm.M_m, tm.h_m, np.zeros(system.nv), tm.J_B, tm.X_T.T,
                                           sol.dV_A, sol.F_A, sol.F_B, tm.h_A, np.zeros(6))
            np.testing.assert_allclose(tau39, tau38, rtol=1e-8, atol=1e-8 * np.abs(tau38).max())
        else:  # strict priority: the lower level only sets the RNS component, P_Am ddθ = P_Am ddθ_a
            assert cmd.ddq[0] == pytest.approx(a[0], rel=1e-9)
    print(f"\nS5 ({null_space}): worst relative |ddq_qp - ddq_eq37| = {worst:.2e}")
    assert worst < REL


def test_surfaces_give_the_centripetal_term():
    # sliding round a cylinder of radius r at speed v needs the normal acceleration -v^2/r: dp^T H dp = v^2/r
    cyl = Cylinder([0.5, 0.0, 0.1], [0, 1, 0], 0.2)
    p = np.array([0.5 + 0.2 * np.cos(0.3), 0.0, 0.1 + 0.2 * np.sin(0.3)])
    v = 0.7 * np.array([-np.sin(0.3), 0.0, np.cos(0.3)])
    assert cyl.gap(p) == pytest.approx(0.0, abs=1e-15)
    assert v @ cyl.hessian(p) @ v == pytest.approx(0.7**2 / 0.2, rel=1e-12)
    np.testing.assert_allclose(cyl.normal(p), [np.cos(0.3), 0, np.sin(0.3)], atol=1e-15)
    plane = Plane([0.711, 0, 0], [-1, 0, 0])
    assert plane.gap(np.array([0.7, 0.3, 0.0])) == pytest.approx(0.011)
    assert np.abs(plane.hessian(p)).max() == 0.0


@pytest.fixture(scope="module")
def short_runs():
    # 1.5 s: the 0.5 s force ramp and the first third of the semicircle (the fastest part starts at 1.25 s)
    return {c: OSF.run(c, duration=1.5, progress=False) for c in ("qp", "osf")}


def test_qp_slides_the_hand_round_the_cylinder_pressing_5_N(short_runs):
    m = short_runs["qp"].metrics
    lg = short_runs["qp"].log
    travel = np.sum(np.linalg.norm(np.diff(lg["hand_pos"], axis=0), axis=1))
    print(f"\nqp: path error rms {m['path_error_rms_mm']:.4f} mm, force error rms {m['force_error_rms_N']:.4f} N, "
          f"hand travel {travel * 1e3:.1f} mm, a1 moved {m['a1_excursion_rad']:.2e} rad")
    assert m["nan_ticks"] == 0 and m["infeasible_ticks"] == 0 and m["contact_lost_ticks"] <= 1  # t=0: F_ref ~ 4e-7 N
    # the targets: 1 mm and 0.5 N; measured ~0.015 mm (the contact's 14 µm penetration) and ~3 mN
    assert m["path_error_rms_mm"] <= 1.0 and m["force_error_rms_N"] <= 0.5
    # the hand really slid round the cylinder: as far as the reference (39.6 mm of the 188 mm semicircle by
    # 1.5 s), within 1 mm
    ref = S.hand_path(S.PATHS["inner"])
    ref_travel = np.sum(np.linalg.norm(np.diff([ref.sample(t)[0] for t in short_runs["qp"].t], axis=0), axis=1))
    assert ref_travel > 0.035 and travel == pytest.approx(ref_travel, abs=1e-3)
    assert lg["normal_force"][-1] == pytest.approx(S.F_REF, abs=0.5)
    # no null-space motion: the shoulder does not accelerate in the model; in MuJoCo it drifts < 1e-3 rad
    assert m["a1_excursion_rad"] < 1e-3
    assert m["link_clearance_min_mm"] > 0  # the links stay clear of the cylinder (they do not collide)
    # issue 3's 1e-8 of the run's largest |q̈_CF| (measured ~4e-11: the closed form's solve for (α, F_B))
    assert m["qp_vs_closed_form_max"] < 1e-8


def test_osf_tracks_equally(short_runs):
    """Equal end-link performance (the paper's claim): OSF within the same targets. (That OSF moves the shoulder
    and the RNS controllers do not is true by construction here, ker M_Am = span(e_a1); the comparison that
    could fail, Fig. 10's, is endlink-osf-singular-end's: tests/test_targets.py, tests/test_endlink_fig10.py.)"""
    osf = short_runs["osf"].metrics
    print(f"\nosf: path error rms {osf['path_error_rms_mm']:.4f} mm, force error rms {osf['force_error_rms_N']:.4f} N")
    assert osf["nan_ticks"] == 0
    assert osf["path_error_rms_mm"] <= 1.0 and osf["force_error_rms_N"] <= 0.5


def test_closed_form_controller_drives_mujoco_like_the_qp(inner):
    # Eqs. 37-38 sending the torques: the same motion as the QP to round-off over 0.8 s (the accelerations agree
    # to ~1e-11 relative per tick; 1e-8 rad allows the closed loop to amplify it). Eq. 38's torque vs the engine's
    # actuated rows at the closed form's own acceleration: median 7e-11 N·m, worst 1.5e-7 N·m on a 2.6 N·m torque
    # (the solve for (α, F_B) is less well conditioned on some ticks); 1e-6 of the torque peak is the bound
    runs = {c: OSF.run(c, duration=0.8, progress=False) for c in ("qp", "closed-form")}
    dq = np.abs(runs["qp"].log["q"] - runs["closed-form"].log["q"]).max()
    m = runs["closed-form"].metrics
    print(f"\nclosed-form vs qp: max |q difference| {dq:.2e} rad; Eq. 38 vs engine rows {m['eq38_vs_eom_max_Nm']:.2e} N·m")
    assert dq < 1e-8
    assert m["eq38_vs_eom_max_Nm"] < 1e-6 * m["tau_peak_Nm"]
