"""The prioritised QP — the certificate against the paper's closed forms, limits, backends, errors.

With no inequality binding, the strict-priority QP must give the closed-form acceleration
``M^+ (F_ref - dM/dt dtheta) + P ddtheta_a`` with ddtheta_a taken from the lower-priority task, to
1e-8 relative: the lower level only acts in the RNS (strict priority), the upper level is met exactly.
"""

import numpy as np
import pytest

import rnsqp
from rnsqp import closed_form as cf
from rnsqp.controller import Controller
from rnsqp.rns import coupling, coupling_bias, coupling_inertia_of
from rnsqp.task import TaskError
from rnsqp.tasks import (BaseAttitude, CompensatingSubsystem, EndLinkMotion, ImposedForce, InertialDamping,
                   JointAcceleration, Posture, Reactionless)

REL = 1e-8


def _rel(a, b):
    return np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-12)


def _state(system, rng, speed=0.3):
    # random joint state well inside the limits, home base pose (no limit binds)
    st = system.keyframe()
    q = st.q.copy()
    qd = system.joint_positions(q)
    for i in range(system.nv):
        if np.isfinite(qd[i]):
            q[i + system._q_offset(i)] += rng.uniform(-0.2, 0.2) if system.stiffness[i] == 0 else rng.uniform(-0.01, 0.01)
    return rnsqp.State(q, speed * rng.normal(size=system.nv))


def _check(system, stack, law, rng, n=3, **kw):
    ctrl = Controller(system, stack, closed_form=law, **kw)
    worst = 0.0
    for _ in range(n):
        cmd = ctrl.step(_state(system, rng))
        assert not cmd.binding, cmd.binding
        assert cmd.levels[0].status == "ok"
        worst = max(worst, cmd.closed_form_diff)
    print(f"{system.name}: worst relative |ddq_qp - ddq_closed_form| = {worst:.2e}")
    assert worst < REL
    return ctrl


@pytest.mark.parametrize("robot,pname", [("space-arm7", "base"), ("space-ets7", "attitude")])
def test_s1_reactionless_eq41_form(robot, pname, rng):
    # full 6-row RNS of the 7-DOF arm; orientation-only RNS (dimension 3) of the ETS-VII-class arm
    s = rnsqp.load(robot)
    p = s.partition(pname)
    a = rng.normal(size=p.n_active)

    def law(ctx):  # Eq. 18 with F_ext = 0 read as zero imposed force: M^+(-dM/dt dtheta) + P ddtheta_a
        c = coupling(ctx.dyn, p)
        return cf.eq41_reactionless_acceleration(c.M_bm, c.Mdot_bm, ctx.state.v[list(p.active)], a)

    _check(s, Reactionless(p) / JointAcceleration(a, name="ddtheta_a"), law, rng)


def test_s1_attitude_feedback_eq18(rng):
    s = rnsqp.load("space-arm7")
    p = s.partition("attitude")
    a = rng.normal(size=p.n_active)
    task = BaseAttitude(kp=4.0, kd=4.0)

    def law(ctx):  # Eq. 18: the pseudoinverse component realises the wanted base angular acceleration
        c = coupling(ctx.dyn, p)
        rows = task.rows(ctx)
        dV_b = rows.b  # wanted angular acceleration
        return cf.eq18_joint_acceleration(c.M_bm, c.M_b, np.zeros(3), dV_b, coupling_bias(ctx.dyn, p), a)

    _check(s, task / JointAcceleration(a, name="ddtheta_a"), law, rng)


@pytest.mark.parametrize("robot,pname,G,law_fn", [
    ("flexible-base", "base", np.diag([20.0, 20, 20, 2, 2, 2]), cf.eq23_damping_acceleration),  # S2, Eq. 23
    ("macro-mini", "macro", 50.0 * np.eye(3), cf.eq27_macro_damping_acceleration),  # S3, Eq. 27
])
def test_s2_s3_damping_injection(robot, pname, G, law_fn, rng):
    s = rnsqp.load(robot)
    p = s.partition(pname)
    a = rng.normal(size=p.n_active)

    def law(ctx):
        c = coupling(ctx.dyn, p)
        return law_fn(c.M_bm, c.Mdot_bm, G, ctx.state.v[list(p.base)], ctx.state.v[list(p.active)], a)

    _check(s, InertialDamping(p, G) / JointAcceleration(a, name="ddtheta_a"), law, rng)


def test_s4_compensating_subsystem_eq30(rng):
    s = rnsqp.load("upper-body")
    p = s.partition("compensate-left")
    right = [f"r{i}" for i in range(1, 8)]
    torso = ["t1", "t2", "t3"]
    a_r = rng.normal(size=7)
    a_c = rng.normal(size=7)
    G = 5.0 * np.eye(2)
    comp = CompensatingSubsystem(p, task_joints=right, gain=G, nonlinear="coriolis")
    stack = (JointAcceleration(a_r, joints=right, name="right_task") + JointAcceleration(np.zeros(3), joints=torso, name="torso_still")) \
        / comp / JointAcceleration(a_c, joints=[f"l{i}" for i in range(1, 8)], name="ddq_ca")

    def law(ctx):
        rr = [s.dof_slices[j].start for j in right]
        M_bc, _ = coupling_inertia_of(ctx.dyn, p, p.active)
        M_br, _ = coupling_inertia_of(ctx.dyn, p, tuple(rr))
        ddq_c = cf.eq30_compensating_acceleration(M_bc, M_br, a_r, comp.base_nonlinear(ctx), G, ctx.state.v[list(p.base)], a_c)
        out = np.full(s.nv, np.nan)
        out[rr] = a_r
        out[[s.dof_slices[j].start for j in torso]] = 0.0
        out[list(p.active)] = ddq_c
        return out

    _check(s, stack, law, rng)


def test_torque_limit_binds_in_qp_not_in_closed_form(rng):
    # A tight limit on joint j2: the QP keeps |tau| <= limit, the closed form exceeds it.
    s = rnsqp.load("space-arm7")
    p = s.partition("base")
    a = 20.0 * rng.normal(size=p.n_active)
    st = _state(s, rng)

    def law(ctx):
        c = coupling(ctx.dyn, p)
        return cf.eq41_reactionless_acceleration(c.M_bm, c.Mdot_bm, ctx.state.v[list(p.active)], a)

    stack = Reactionless(p) / JointAcceleration(a, name="ddtheta_a")
    free = Controller(s, stack, closed_form=law, joint_limits=False).step(st)
    rl_only = Controller(s, Reactionless(p), joint_limits=False).step(st)  # minimum-norm reactionless
    # on the joint where the null-space input raises the torque most, a limit between the
    # reactionless-only torque and the closed form's: level 1 stays feasible, level 2 must give way
    k = int(np.argmax(np.abs(free.closed_form_tau) - np.abs(rl_only.tau)))
    lim = 0.5 * (abs(rl_only.tau[k]) + abs(free.closed_form_tau[k]))
    assert abs(free.closed_form_tau[k]) > abs(rl_only.tau[k]) + 1.0
    s.torque_lower[k], s.torque_upper[k] = -lim, lim
    cmd = Controller(s, stack, closed_form=law, joint_limits=False).step(st)
    print(f"limit {lim:.3f}: tau_qp[j2] = {cmd.tau[k]:.3f}, tau_closed_form[j2] = {cmd.closed_form_tau[k]:.3f}")
    assert abs(cmd.closed_form_tau[k]) > lim + 1e-3
    assert abs(cmd.tau[k]) <= lim * (1 + 1e-9)
    assert any(b.startswith(f"torque:{s.actuator_names[k]}") for b in cmd.binding)
    assert cmd.levels[0].status == "ok"  # the reactionless level is still met exactly
    assert cmd.residuals["reactionless"] < 1e-8 * (1 + np.abs(cmd.ddq).max())


@pytest.mark.parametrize("solver,tol", [("proxsuite", 1e-8), ("daqp", 1e-8), ("osqp", 1e-5)])
def test_backends_agree(solver, tol, rng):
    s = rnsqp.load("space-arm7")
    p = s.partition("base")
    stack = Reactionless(p) / EndLinkMotion("tool", kp=50.0, kd=10.0) / Posture(kp=5.0, kd=4.0)
    st = _state(s, rng)
    ref = Controller(s, stack).step(st)
    other = Controller(s, stack, solver=solver).step(st)
    assert _rel(other.ddq, ref.ddq) < tol


def test_backends_agree_with_a_binding_limit(rng):
    # A torque limit that level 1 cannot live with: every solver must reach the same optimal residual at
    # each level (strict priority is defined by the residuals) and keep the limit. The cascades also give
    # the same q-dot-dot; "hqp" may not: this problem has a direction that keeps both levels' residual
    # vectors and moves the limited torque by only 1e-11 relative, which DAQP, within its feasibility
    # tolerance, follows and the strictly feasible cascades do not (measured: same residuals to 1e-10).
    s = rnsqp.load("space-arm7")
    p = s.partition("base")
    k = s.actuator_names.index("j2")
    s.torque_lower[k], s.torque_upper[k] = -5.0, 5.0
    stack = Reactionless(p) / JointAcceleration(20.0 * rng.normal(size=7), name="ddtheta_a")
    st = _state(s, rng)
    ref = Controller(s, stack, solver="proxsuite", joint_limits=False).step(st)
    assert ref.binding
    for solver, tol in (("hqp", 1e-8), ("daqp", 1e-9), ("osqp", 1e-5)):
        cmd = Controller(s, stack, solver=solver, joint_limits=False).step(st)
        assert abs(cmd.tau[k]) <= 5.0 * (1 + 1e-9), solver
        if solver != "hqp":
            assert _rel(cmd.ddq, ref.ddq) < tol, solver
        # level 1's optimal residual is the same for every solver, lower levels may only be better by
        # round-off-sized slack in the limit
        assert abs(cmd.residuals["reactionless"] - ref.residuals["reactionless"]) <= tol * (1 + ref.residuals["reactionless"]), solver
        assert cmd.residuals["ddtheta_a"] <= ref.residuals["ddtheta_a"] * (1 + tol), solver


def test_warm_start_needs_fewer_iterations_on_a_nearby_tick(rng):
    s = rnsqp.load("space-arm7")
    p = s.partition("base")
    k = s.actuator_names.index("j2")
    s.torque_lower[k], s.torque_upper[k] = -5.0, 5.0  # an active constraint: the solver must work
    stack = Reactionless(p) / JointAcceleration(20.0 * rng.normal(size=7), name="ddtheta_a")
    st = _state(s, rng)
    ctrl = Controller(s, stack, joint_limits=False, solver="proxsuite")
    first = ctrl.step(st).levels[1].iterations
    st2 = rnsqp.State(st.q, st.v * (1 + 1e-4))
    second = ctrl.step(st2).levels[1].iterations
    cold = Controller(s, stack, joint_limits=False, solver="proxsuite").step(st2).levels[1].iterations
    print(f"proxsuite iterations: first {first}, warm second {second}, cold second {cold}")
    assert second < cold


def test_infeasible_level_is_named_and_lower_levels_still_solve(rng):
    s = rnsqp.load("space-arm7")
    p = s.partition("attitude")  # a 4-dimensional RNS leaves room below level 2
    # two contradicting equality tasks on the same joint at level 2: met in least squares
    stack = Reactionless(p) / (JointAcceleration([1.0], joints=["j1"], name="a") + JointAcceleration([-1.0], joints=["j1"], name="b")) \
        / Posture(kp=1.0, kd=1.0, name="posture")
    cmd = Controller(s, stack).step(_state(s, rng))
    assert cmd.levels[0].status == "ok"
    assert cmd.levels[1].status == "unmet" and 2 in cmd.unmet and not cmd.infeasible
    assert cmd.residuals["a"] > 0.5 and cmd.residuals["b"] > 0.5
    assert cmd.levels[2].status in ("ok", "unmet")  # solved, not skipped
    assert np.all(np.isfinite(cmd.tau))


def test_bad_inputs_give_clear_errors(rng):
    s = rnsqp.load("space-arm7")
    p = s.partition("base")
    ctrl = Controller(s, Reactionless(p) / Posture())
    st = _state(s, rng)
    bad = rnsqp.State(st.q.copy(), st.v.copy())
    bad.v[3] = np.nan
    with pytest.raises(ValueError, match=r"velocity v is not finite at indices \[3\]"):
        ctrl.step(bad)
    with pytest.raises(TaskError, match="reference value has shape"):
        Controller(s, Reactionless(p) / EndLinkMotion("tool", target=[0.1, 0.2])).step(st)
    with pytest.raises(TaskError, match="no frame 'hand'"):
        Controller(s, EndLinkMotion("hand"))
    with pytest.raises(TaskError, match="no joint 'elbow'"):
        Controller(s, Posture(joints=["elbow"]))
    with pytest.raises(TaskError, match="reference value is not finite"):
        Controller(s, ImposedForce(p, reference=[0, 0, np.nan, 0, 0, 0])).step(st)
    with pytest.raises(ValueError, match="repeated: posture"):
        Controller(s, Posture() / Posture())


def test_stack_reads_like_its_priorities():
    s = rnsqp.load("space-arm7")
    stack = Reactionless("base") / (EndLinkMotion("tool") + 0.1 * Posture(name="soft")) / Posture()
    assert [lvl.names for lvl in stack.levels] == [["reactionless"], ["endlink:tool", "soft"], ["posture"]]
    table = Controller(s, stack).describe()
    print(table)
    assert table.splitlines()[0] == "solver: hqp"
    assert "reactionless" in table and table.splitlines()[2].split()[-1] == "6"  # 6 rows: the base's wrench


def test_s6_foot_moment_rns_eq41_with_a_planar_sole_contact(rng):
    # Sagittal HOAP-2-class model standing on its sole (planar contact: unilateral, friction, CoP).
    # Eq. 41: zero imposed foot moment, ddtheta = -M_fm^+ dM_fm/dt dtheta + P_fm ddtheta_a.
    from rnsqp.tasks import PlanarContact

    s = rnsqp.load("balance-sagittal")
    p = s.partition("foot-moment")
    a = 0.5 * rng.normal(size=p.n_active)
    sole = PlanarContact("sole_center", length=0.095, width=0.065, mu=1.0, name="sole")

    def law(ctx):
        c = coupling(ctx.dyn, p)
        return cf.eq41_reactionless_acceleration(c.M_bm, c.Mdot_bm, ctx.state.v[list(p.active)], a)

    ctrl = Controller(s, Reactionless(p) / JointAcceleration(a, name="ddtheta_a"), contacts=[sole], closed_form=law)
    st = s.keyframe()
    st = rnsqp.State(st.q, np.r_[0.0, 0.0, 0.0, 0.1 * rng.normal(size=2)])  # foot at rest on the floor
    cmd = ctrl.step(st)
    assert not cmd.binding and cmd.levels[0].status == "ok"
    print(f"balance-sagittal: relative |ddq_qp - ddq_closed_form| = {cmd.closed_form_diff:.2e}")
    assert cmd.closed_form_diff < REL
    # the foot stays put and carries the robot: vertical force = m g + the CoM's vertical acceleration
    assert np.abs(cmd.ddq[:3]).max() < 1e-9
    f = cmd.forces["sole"]
    dyn = ctrl.context(st).dyn
    mass = sum(s.model.inertias[i].mass for i in range(1, s.model.njoints))
    acc_z = (dyn.com_jacobian @ cmd.ddq + dyn.com_drift)[2]
    assert f[2] == pytest.approx(mass * (9.81 + acc_z), rel=1e-6)
    assert abs(f[4]) <= 0.5 * 0.095 * f[2] + 1e-9  # centre of pressure inside the sole


def test_hqp_is_lexicographic_on_talos_with_binding_contacts():
    # Talos on two flat feet, CoM / hand / posture as three strict levels, the CoM asked to accelerate
    # more than the soles' friction and CoP rows allow: the contact limits bind. Strict priority means no
    # level may be given up for a lower one. Reference: the proxsuite cascade (one QP per level, an
    # independent implementation). Level by level, hqp must do at least as well (1e-6 relative: both
    # solve the same problem; the cascade's own tolerance is looser) and keep the physics and contacts.
    # (DAQP's one-call hierarchical mode failed exactly this: it gave up 1.9 m/s^2 of CoM for posture.)
    import warnings

    from rnsqp.benchmarks import bench_talos as bt

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = rnsqp.load("talos")
    st = s.keyframe()
    rng = np.random.default_rng(0)
    hqp = bt.rnsqp_controller(s, st, strict=True)
    cascade = bt.rnsqp_controller(s, st, strict=True, solver="proxsuite")
    bound = 0
    for i in range(6):
        x = rnsqp.State(st.q, 0.05 * rng.normal(size=s.nv), 0.001 * i)
        a, b = hqp.step(x), cascade.step(x)
        assert not a.infeasible and not [r for r in a.binding if "violated" in r], a.binding
        bound += bool(a.binding)
        if b.infeasible:  # the cascade did not converge on this tick: nothing to compare against
            continue
        for name in ("com", "hand"):
            assert a.residuals[name] <= b.residuals[name] * (1 + 1e-6) + 1e-6, (i, name, a.residuals, b.residuals)
    assert bound >= 3  # the limits really bind on these ticks (else this test would prove nothing)


def test_posture_target_by_joint_name_equals_the_same_target_by_order(rng):
    # {name: position} and the same positions in the order of joints= are one task: the same rows
    s = rnsqp.load("space-arm7")
    st = _state(s, rng)
    names = ["j7", "j2"]
    by_name = Posture({"j7": 0.3, "j2": -0.2}, kp=5.0, kd=4.0)
    by_order = Posture([0.3, -0.2], kp=5.0, kd=4.0, joints=names)
    a = Controller(s, by_name, joint_limits=False).step(st).ddq
    b = Controller(s, by_order, joint_limits=False).step(st).ddq
    assert np.array_equal(a, b)
    assert abs(a[s.dof_slices["j7"].start] - (5.0 * (0.3 - s.joint_positions(st.q)[s.dof_slices["j7"].start])
                                               - 4.0 * st.v[s.dof_slices["j7"].start])) < 1e-9
    with pytest.raises(TaskError, match="no joint 'elbow'"):
        Controller(s, Posture({"elbow": 0.0}))


def test_one_binding_limit_is_solved_exactly_without_a_qp(rng):
    # A torque limit that only the lower level's motion breaks (set between the reactionless-only torque
    # and the one with the lower level, on the joint where that level adds most): level 1 stays feasible,
    # the unconstrained optimum breaks exactly that one limit, so it is active at the constrained optimum
    # (convexity) and "hqp" solves the hierarchy with it held at its bound, no QP. Reference: the proxsuite
    # cascade, an independent implementation: the optimum is unique here, the same q-dot-dot to 1e-8.
    s = rnsqp.load("space-arm7")
    p = s.partition("base")
    a = 20.0 * rng.normal(size=7)
    stack = Reactionless(p) / JointAcceleration(a, name="ddtheta_a")
    st = _state(s, rng)
    free = Controller(s, stack, joint_limits=False).step(st)
    rl_only = Controller(s, Reactionless(p), joint_limits=False).step(st)
    k = int(np.argmax(np.abs(free.tau) - np.abs(rl_only.tau)))
    assert abs(free.tau[k]) > abs(rl_only.tau[k]) + 1.0
    lim = 0.5 * (abs(rl_only.tau[k]) + abs(free.tau[k]))
    s.torque_lower[k], s.torque_upper[k] = -lim, lim
    hqp = Controller(s, stack, joint_limits=False)
    cmd = hqp.step(st)
    ref = Controller(s, stack, joint_limits=False, solver="proxsuite").step(st)
    print(f"level-1 residual {cmd.residuals['reactionless']:.1e}, relative ddq difference to the cascade "
          f"{_rel(cmd.ddq, ref.ddq):.1e}")
    assert hqp.qp.last_path == "exact, one limit"
    assert any(b.startswith(f"torque:{s.actuator_names[k]}") for b in cmd.binding) and abs(cmd.tau[k]) <= lim * (1 + 1e-9)
    assert cmd.residuals["reactionless"] < 1e-8 * (1 + np.abs(cmd.ddq).max())  # level 1 still met exactly
    assert _rel(cmd.ddq, ref.ddq) < 1e-8


def test_a_level_the_levels_above_decide_changes_nothing():
    # Strict priority: when the levels above leave a lower level's rows nothing to act on, that level cannot
    # move the answer. Built so that its projection is round-off, not exact zeros: level 1 fixes two of the
    # three coordinates along a random rotation R (rows R[:2]); level 2 asks R[0] x = 5, which level 1 already
    # decides (R[0] x = 1), so R[0] N is ~1e-17, not 0. The answer must be level 1's minimum-norm solution
    # R[:2]^T [1, 2] (to round-off); a rank test relative to the projected rows alone took the round-off as a
    # full-rank row and answered |x| ~ 1e17 (the balance lift-leg's double support hit this: its posture level
    # has no motion left once both soles and the foot moment are met).
    from rnsqp.hqp import SequentialDAQP
    from rnsqp.qp import HardConstraints
    from rnsqp.task import TaskRows

    R = np.linalg.qr(np.random.default_rng(3).normal(size=(3, 3)))[0]
    hard = HardConstraints(np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)), np.zeros(0), np.zeros(0), [])
    levels = [[("fix", TaskRows(R[:2].copy(), np.array([1.0, 2.0])), 1.0)],
              [("decided", TaskRows(R[:1].copy(), np.array([5.0])), 1.0)]]
    assert 0.0 < np.abs(R[:1] @ R[2]).max() < 1e-14  # the projection is round-off, as on a real tick
    x = SequentialDAQP().solve(hard, levels).x
    assert np.allclose(x, R[:2].T @ np.array([1.0, 2.0]), rtol=0.0, atol=1e-12), x
