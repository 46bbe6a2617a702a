"""The independent certificate (rnsqp/sim/mujoco_reference.py): the paper's reactionless laws from MuJoCo's matrices.

Physical facts checked:

* MuJoCo's and Pinocchio's joint-space inertia are the same matrix in their two coordinate systems
  (``M_mj = T^T M_pin T``): the space robots have no armature, so nothing but round-off may separate them.
* ``dM_bm/dt dtheta`` equals MuJoCo's base-row bias at the reactionless velocity (base at rest; free linear rows
  at zero linear momentum when eliminated): checked against a central difference of ``mj_fullM`` along the
  joint motion, without Pinocchio.
* In closed loop, the QP's planned accelerations equal the law computed from MuJoCo's matrices on every tick
  where nothing binds (S1: space-arm7, space-ets7, space-attitude), and on space-attitude's ticks where the
  j3 limit binds the plan departs from the unconstrained law by O(1) (the certificate sees the limit); there the
  plan is the law with j3 held at its bound, which the reference computes itself (MuJoCo's jnt_range, qpos,
  qvel and the rule's documented parameters): equal to the plan's bound to round-off on every such tick.
* The independent bound is the largest acceleration the documented condition allows (random states), and one
  with a_brake, the margin or the period 1 % off is told apart on the run.
* The same on the elastic bases (S2 flexible-base, S3 macro-mini): Eq. 23 / 27 with the centered task's
  additions from MuJoCo's M, bias and a central difference of ``mj_fullM`` for dM/dt.
* S5 (end-link, fixed B): both RNS controllers' plans are the joint acceleration Eq. 37 characterises, from
  MuJoCo's M, bias, site Jacobian and its rate; MuJoCo's summed M_Am equals Pinocchio's end-link M_Am.
* S6 (planar balance): the plans' joint rows are Eq. 41 + M_fm^+ F_ref from MuJoCo's M and its central
  difference, F_ref being the tick's input.
* S6 lift-leg (balance-frontal-liftleg): the single-support plans are the cascade F_ref / lifted-sole height /
  posture from MuJoCo's M, its central difference, the sole site's Jacobian and its rate; the hold plans the same
  with the unloaded sole's y, z, roll rows held on the floor; the double-support plans the cascade both soles held
  / F_ref / posture, from the two sole sites' Jacobians and rates.
* S4 (upper body on a flexible base): the plans are Eq. 30 with the task arm's hand law (and upper-body-torso's
  static balance inside ker M_bc) from MuJoCo's M, bias, the hand site's Jacobian and its rate, the CoM's.
* S7 (cleaning, Eq. 37 for a free B): both controllers' plans, all 13 rows, are the acceleration that Eq. 37 with
  its Lagrange multipliers (foot wrench; the foot still, the U-joint torque-free) and the damped RNS term, or
  cleaning-balance's CoP row, defines, from MuJoCo's M, bias, site/body Jacobians and their rates; MuJoCo's M_Am
  (from M and A's body Jacobian) equals Pinocchio's end-link M_Am. With the pad hand (friction fed forward against
  the planned velocity, the pad kept flat, the spin PD) the plans and their contact multipliers are the reference's;
  there kinematics alone fixes q̈, so the friction and f_n are certified through the multipliers.
* A law with a 1 % wrong gain or input is told apart (the certificate can fail).

Tolerances. Round-off of the reference: one solve with MuJoCo's M (condition number <= 4e4 measured at the
home states) and an SVD of M_bm (condition <= 5e2) cost ~cond * eps = 4e4 * 2.2e-16 ~ 1e-11 relative each;
M itself differs between MuJoCo and Pinocchio by <= 6e-15 relative (measured, 20 random states). 1e-8 is
~1000x that bound (measured in closed loop: 2e-14 .. 5e-14); a modelling difference (armature, a wrong
inertia convention, a wrong frame of the free-joint velocity) would show at 1e-3 or more. On the elastic bases
M is worse conditioned (3.5e5 flexible-base, 4.5e6 macro-mini: cond * eps <= 1e-9) and dM/dt is a central
difference (step 1e-5 of joint motion: truncation and round-off each ~1e-11; measured 2.6e-11 and 6e-11 over 2 s,
2.3e-9 with a 1e-4 step, the h^2 of truncation): 1e-8 stays 10x above the worse bound. S5: the reference's
4x4 system has cond 1.7e4-2.2e4 on both paths (round-off ~5e-12), and the law's own least-squares solve for
(α, F_B) is worse conditioned (measured 1e-11 for qp, 7e-11 for closed-form): 1e-8 is 100x above. S6: M_fm is
one row (its pseudoinverse exact to eps), dM_fm/dt a central difference as above (measured 4e-13 .. 1.4e-12).
S6 lift-leg, single support (measured with the former switch rule, lift at 0.597 s, over the 403 ticks of the
first second): the reference's level-1 and
level-2 rows are single rows (pseudoinverses exact to eps), the stacked 4 x 4 system of its three levels (rows
normalised) has cond 4.1-5.0, the sole row loses <= 2.6x of its norm inside ker M_fm, the plan's M has cond
1.08e5 (cond * eps ~ 2.4e-11), dM/dt's central difference changes by 3e-9 relative from step 1e-5 to 1e-4 (the
h^2 truncation: ~3e-11 at 1e-5): the bound is ~1e-10, 1e-8 is 100x above (measured 6.1e-13 qp, 6.9e-13
closed-form); a 1 % wrong gain shows at 4e-3. Double support (then the 597 ticks before the switch): the two soles'
6 rows and the foot-moment row decide all 7 coordinates, a square system of cond 62.6-62.7 (rows normalised), with
the same M and central difference: 1e-8 is far above (measured 3.0e-13 relative, 3.8e-12 m/s² | rad/s² absolute);
a 1 % wrong F_ref or contact kd shows at 9.9e-3 and 1.8e-4. With the two-sole design (hold, lift only within one
sole's reach; nominal 6 N over 2 s, lift at 1.405 s): 1.1e-12 relative over 1,984 ticks, double support 1.7e-11 and
single support 1.4e-11 absolute of |ddq| <= 15.6; the hold phase (12 N, 2 s, the hold's rest place on the stance
sole) 1.1e-12 relative over 1,453 ticks, its three sole rows inside ker M_fm with sigma_min >= 0.021 sigma_max
(cond <= 50, measured with the former rest place over 1,475 ticks): 1e-8 is far above all of them.
S4: cond M <= 1.1e5 (the plan's solve), the reference's own M_bb 1.02, J_r <= 3.6, M_bc <= 3.2, the balance rows
over the RNS input <= 16 (measured over 3 s runs): cond * eps <= 2.4e-11, 1e-8 is 400x above (measured 2.3e-13 ..
6.7e-13); a 1 % wrong gain shows at ~1e-4. S7: the reference's equilibrated 19 x 19 system has cond <= 135, M_Am
<= 2e2; the plans carry cond M <= 3.7e5 and (closed form) its 8 x 8 multiplier system 1.3e6-1.6e6, ~3.5e-10
relative: 1e-8 is 30x above (measured 7.8e-12 .. 1.4e-10); a 1 % wrong gain shows at 2e-4 .. 6e-2. Joint-limit
bounds (``JointBounds.round_off``): the distance to the range end is formed in different orders (<= 8 eps pi rad
apart) and the rule amplifies it by <= 2/T²: 1.1e-8 rad/s² at 1 ms (measured 1.2e-14); a 1 % wrong a_brake, margin
or period shows at 0.019 .. 5.3 rad/s².
S7's pad hand:
the reference's 21 x 21 system cond <= 138, the plans' cond M <= 5.5e5, the closed form's 8 x 8 system <= 375:
cond * eps <= 1.2e-10, 1e-8 is 80x above (measured q̈ 1.1e-13 .. 2.2e-13, multipliers 3.3e-13 .. 2.5e-12).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import rnsqp
from rnsqp.sim.mujoco_reference import (METRIC, JointBounds, MujocoReactionless, ReferenceCertificate,
                                        joint_acceleration_bound)
from rnsqp.sims.registry import SCENARIOS

AGREE = 1e-8  # relative; see the module doc
CASES = [("space-arm7", "base"), ("space-ets7", "attitude"), ("space-arm7", "attitude")]


def _random_data(system, rng):
    d = system.make_mujoco_data(system.keyframe())
    free = system.bridge.free[0]
    joints = [i for i in range(system.mj_model.nq) if not free.qadr <= i < free.qadr + 7]
    d.qpos[joints] += rng.uniform(-1.0, 1.0, len(joints))
    d.qvel[:] = rng.uniform(-1.0, 1.0, system.nv)
    mujoco.mj_forward(system.mj_model, d)
    return d


@pytest.mark.parametrize("robot", ["space-arm7", "space-ets7"])
def test_mujoco_and_pinocchio_inertia_are_one_matrix(robot):
    system = rnsqp.load(robot)
    assert not np.any(system.mj_model.dof_armature), "armature would add to MuJoCo's M only"
    rng = np.random.default_rng(0)
    for _ in range(10):
        d = _random_data(system, rng)
        st = system.state_from_mujoco(d)
        M = np.zeros((system.nv, system.nv))
        mujoco.mj_fullM(system.mj_model, d, M)
        T = system.bridge.velocity_map(st.q)
        M_pin = T.T @ system.dynamics(st.q, st.v).M @ T
        # round-off of two recursive algorithms over ~10 bodies: a few hundred eps of |M|
        assert np.max(np.abs(M - M_pin)) <= 1e-13 * np.max(np.abs(M))


@pytest.mark.parametrize("robot,partition", CASES)
def test_coupling_rate_is_the_bias_at_the_reactionless_velocity(robot, partition):
    system = rnsqp.load(robot)
    ref = MujocoReactionless(system, system.partition(partition), 40.0, lambda t: 0.0)
    rng = np.random.default_rng(1)
    h = 1e-5  # s: central-difference truncation ~ (h |dtheta|)^2 |M'''| / 6 ~ 1e-10 relative; round-off eps/h ~ 2e-11
    for _ in range(5):
        d = _random_data(system, rng)
        M = ref._mass(d)
        rate = ref._coupling_rate(d, M)
        th = d.qvel[ref.m]

        def coupling_at(step):  # reduced M_bm with the joints moved along dtheta, the base pose held
            dd = mujoco.MjData(system.mj_model)
            dd.qpos[:] = d.qpos
            dd.qpos[system.mj_model.jnt_qposadr[1]:] += step * th  # hinge qpos follow the free joint's 7
            mujoco.mj_forward(system.mj_model, dd)
            return ref._reduce(ref._mass(dd), np.zeros(system.nv), ref.m)[0]

        fd = (coupling_at(h) - coupling_at(-h)) / (2 * h) @ th
        assert np.max(np.abs(rate - fd)) <= 1e-7 * np.max(np.abs(fd))


def _run(name: str, controller: str, duration: float):
    return SCENARIOS[name].run(controller, duration=duration, progress=False)


def _in_link_axes(d, link: int, M_world: np.ndarray) -> np.ndarray:
    """A 6-row coupling inertia in world axes (linear rows first, then angular) expressed in body ``link``'s axes."""
    R = d.xmat[link].reshape(3, 3)
    return np.vstack([R.T @ M_world[:3], R.T @ M_world[3:]])


def _gaps(setup, good: ReferenceCertificate, others: dict[str, ReferenceCertificate], duration: float = 1.0):
    """Simulate ``setup`` (qp) with its own certificate ``good`` and ``others`` (references with a wrong input)
    beside it on the same run; assert ``good`` agrees and return each other's gap ``{name: max relative}``."""
    setup.certificates = [good, *others.values()]
    setup.simulate("qp", duration)
    assert good.metrics()[f"{METRIC}_max"] <= AGREE
    return {k: c.metrics()[f"{METRIC}_max"] for k, c in others.items()}


@pytest.mark.parametrize("name", ["space-arm7", "space-ets7"])
@pytest.mark.parametrize("controller", ["qp", "closed-form"])
def test_plan_equals_the_mujoco_law_on_every_tick(name, controller):
    m = _run(name, controller, 0.5).metrics
    assert m[f"{METRIC}_ticks"] == m["ticks"] == 500 and m[f"{METRIC}_binding_ticks"] == 0
    assert m["mujoco_closed_form_ddq_norm_max"] > 0.1  # the arm accelerates: not a comparison of zeros
    assert m[f"{METRIC}_max"] <= AGREE


@pytest.mark.parametrize("name", ["flexible-base", "macro-mini"])
def test_damping_injection_equals_the_mujoco_law(name):
    m = _run(name, "qp", 0.5).metrics
    assert m[f"{METRIC}_ticks"] == m["ticks"] == 500 and m[f"{METRIC}_binding_ticks"] == 0
    assert m["mujoco_closed_form_ddq_norm_max"] > 0.1  # the base rings and the arm damps it: not zeros
    assert m[f"{METRIC}_max"] <= AGREE


def check_bounds(cert: ReferenceCertificate) -> dict:
    """The plan's joint-limit bounds against the documented rule's (``cert.bound_summary``): equal to round-off
    (``JointBounds.round_off``) on every held tick, whichever rule gives the bound, and the law held at those
    independent bounds is the plan (``_held_max``)."""
    s, m = cert.bound_summary(), cert.metrics()
    for rule, r in s.items():
        assert r["off"] == 0, (rule, r)
    assert m[f"{METRIC}_bound_off_ticks"] == 0 and m[f"{METRIC}_held_ticks"] > 0
    assert m[f"{METRIC}_held_max"] <= AGREE
    return s


def test_joint_bound_is_the_largest_viable_acceleration():
    """The independent bound meets the documented condition ``v1² <= 2 a_b (q_max - m - q1)`` with equality and is
    the largest that does (1e-6 rad/s² more breaks it), on random viable states near and far from the end, moving
    toward and away from it, at 1 ms and 20 ms; the lower side is the mirror image of the upper."""
    rng = np.random.default_rng(1)
    checked = 0
    for T in (1e-3, 0.02):
        b = JointBounds(horizon=T)
        for _ in range(200):
            D = 10.0 ** rng.uniform(-9, -1)
            v = rng.uniform(-1.0, 1.0) * math.sqrt(2.0 * b.brake * D)  # inside the viable set
            q = 1.0 - b.margin - D
            a, rule = joint_acceleration_bound(q, v, (-1.0, 1.0), "upper", b, b.brake, "j")
            if rule != "parabola":
                continue
            checked += 1

            def g(x):
                return (v + x * T) ** 2 - 2.0 * b.brake * (1.0 - b.margin - (q + v * T + 0.5 * x * T * T))

            assert abs(g(a)) <= 1e-12 * max(1.0, v * v) and g(a + 1e-6) > 0.0, (T, D, v, rule)
            assert joint_acceleration_bound(-q, -v, (-1.0, 1.0), "lower", b, b.brake, "j") == (-a, rule)
    assert checked == 400  # inside the viable set the parabola decides every state


def test_joint_bound_equals_the_engines_on_every_branch():
    """The reference's bound (its own code, from the documented rule) against the engine's
    (rnsqp/formulation.py ``viable_acceleration_bounds``) state by state, on random states that reach every rule:
    inside the viable set (parabola), too fast for any root (brake), past the end (past), beyond v_max (velocity) and
    a finite acceleration limit, both sides, at 1 ms and 20 ms; equal to the round-off of ``JointBounds.round_off``
    (scaled by the bound's size)."""
    from rnsqp.formulation import viable_acceleration_bounds

    rng = np.random.default_rng(2)
    seen: set = set()
    for T in (1e-3, 0.02):
        for _ in range(400):
            a_b, v_max = rng.uniform(2.0, 20.0), rng.choice([math.inf, rng.uniform(0.2, 2.0)])
            a_max = rng.choice([math.inf, rng.uniform(5.0, 50.0)])
            b = JointBounds(horizon=T, v_max={"j": v_max}, a_max={"j": a_max} if math.isfinite(a_max) else {})
            brake = a_max if math.isfinite(a_max) else a_b
            q, v = rng.uniform(-1.05, 1.05), rng.uniform(-3.0, 3.0)
            lo, hi = viable_acceleration_bounds(np.array([q]), np.array([v]), np.array([-1.0]), np.array([1.0]),
                                                np.array([v_max]), np.array([brake]), np.array([a_max]), T, b.margin)
            for side, engine in (("upper", hi[0]), ("lower", lo[0])):
                ref, rule = joint_acceleration_bound(q, v, (-1.0, 1.0), side, b, brake, "j")
                seen.add(rule)
                assert abs(ref - engine) <= b.round_off * max(1.0, abs(engine)), (T, q, v, side, rule, ref, engine)
    assert {"parabola", "brake", "past", "velocity", "acceleration"} <= seen, seen


@pytest.fixture(scope="module")
def attitude():
    """space-attitude qp, 4 s (j3's lower limit binds from 3.03 s on): its certificate and, on the same run, the
    reference with j3 held 1 % away from the independent bound, and with the bound's a_brake, margin or period
    1 % off."""
    import dataclasses

    from rnsqp.sims import space

    setup = space.build_attitude("qp")
    good = setup.certificates[0]
    law = good.law

    class OffHeld:
        model, dofs = law.model, getattr(law, "dofs", None)

        def reset(self):
            law.reset()

        def ddq(self, data):
            return law.ddq(data)

        def ddq_held(self, data, held):
            return law.ddq(data, {d: 1.01 * a for d, a in held.items()})

    b = good.bounds
    bad = {"held": ReferenceCertificate(OffHeld(), bounds=b),
           "a_brake": ReferenceCertificate(law, bounds=dataclasses.replace(b, brake=1.01 * b.brake)),
           "margin": ReferenceCertificate(law, bounds=dataclasses.replace(b, margin=1.01 * b.margin)),
           "horizon": ReferenceCertificate(law, bounds=dataclasses.replace(b, horizon=1.01 * b.horizon))}
    setup.certificates = [good, *bad.values()]
    run = setup.simulate("qp", 4.0)
    return run, good, bad


def test_space_attitude_binding_ticks_measured_apart(attitude):
    """Eq. 18 with the attitude PD: equal where nothing binds; where j3's limit binds the QP departs from the law
    (the limit takes a finite share of the motion: measured 0.69), and is the law with j3 held at its bound --
    computed by the reference from MuJoCo's jnt_range, qpos, qvel and the rule's parameters, not the plan's --
    with M_bm's rows and the null-space input below it (measured 2.3e-15 relative over all 968 binding ticks). The
    bound itself: equal to the plan's to 1.2e-14 rad/s² on every one of them (the rule's parabola decides all)."""
    run, cert, _ = attitude
    m = {**run.metrics, **cert.metrics()}
    assert m[f"{METRIC}_ticks"] + m[f"{METRIC}_binding_ticks"] == m["ticks"]
    assert m[f"{METRIC}_binding_ticks"] == m["binding_ticks"]["joint_limit:j3:lower"] > 0
    assert m[f"{METRIC}_max"] <= AGREE
    assert m[f"{METRIC}_binding_max"] > 1e-2
    assert m[f"{METRIC}_held_ticks"] == m[f"{METRIC}_binding_ticks"] and m[f"{METRIC}_held_skipped_ticks"] == 0
    rules = check_bounds(cert)
    assert rules["parabola"]["ticks"] > 100


def test_held_comparison_tells_a_wrong_held_value_or_bound_apart(attitude):
    """Not vacuous: holding j3 1 % away from the bound moves the reference far beyond the tolerance (the lower
    levels fill what j3 leaves: measured 2.6e-3 relative), and a rule with a_brake, the margin or the period 1 %
    off gives bounds far from the plan's, >= 1e3 x the round-off tolerance, on >= 100 ticks (measured: a_brake on
    all 968, by up to 2.0 rad/s²; the margin puts the resting joint 1e-6 rad past the end, 926 ticks by up to 5.3;
    the period on all 968, by up to 0.019)."""
    _, good, bad = attitude
    g, h = good.metrics(), bad["held"].metrics()
    compared = g[f"{METRIC}_held_ticks"] - g[f"{METRIC}_bound_off_ticks"]  # the ticks where the bounds agree
    assert h[f"{METRIC}_held_ticks"] - h[f"{METRIC}_bound_off_ticks"] == compared > 100
    assert g[f"{METRIC}_held_max"] <= AGREE < 1e-3 * h[f"{METRIC}_held_max"], (g, h)
    for name in ("a_brake", "margin", "horizon"):  # measured: 968 ticks off by <= 2.0, 926 by <= 5.3, 968 by <= 0.019
        r = bad[name].bound_summary()
        off = [x for x in r.values() if x["off"]]
        assert sum(x["off"] for x in off) > 100 and max(x["max"] for x in off) > 1e3 * good.bounds.round_off, (name, r)


def test_a_wrong_gain_is_told_apart():
    """The certificate is not vacuous: the reference with kv 1 % off disagrees far beyond the tolerance."""
    from rnsqp.sims import space

    setup = space.build_reactionless("space-arm7", "base", "qp")
    good = setup.certificates[0]
    bad = ReferenceCertificate(MujocoReactionless(setup.system, setup.system.partition("base"), 1.01 * space.KV,
                                                  space.swing_profile, initial=space.initial_direction(
                                                      setup.system, setup.system.partition("base"), "space-arm7")),
                               bounds=good.bounds)
    assert _gaps(setup, good, {"kv": bad}, 0.2)["kv"] > 1e3 * AGREE


def test_cascade_asked_to_be_defined_refuses_a_level_short_of_rank():
    """The references' cascade with ``defined``: levels met exactly and the last deciding all that is left give the
    same point as without it (here a 3-variable toy: one row, then two rows in what it leaves); a second level
    that the first already decides (its rows dependent on it: rank 1 of 2 in ker A1), or a last level that leaves
    a direction free, or a middle level with nothing left to meet it, is refused with a warning naming the law and
    the level."""
    from rnsqp.sim.mujoco_reference import cascade

    A1, b1 = np.array([[1.0, 2.0, 0.0]]), np.array([1.0])
    A2, b2 = np.array([[0.0, 1.0, 1.0], [1.0, 0.0, 1.0]]), np.array([0.5, -1.0])
    x, N = cascade([(A1, b1), (A2, b2)], 3, "toy")
    assert N.shape == (3, 0) and np.allclose(A1 @ x, b1) and np.allclose(A2 @ x, b2)
    assert np.allclose(x, cascade([(A1, b1), (A2, b2)], 3)[0], atol=1e-14)
    with pytest.warns(UserWarning, match="toy, level 1"):  # rank 0 once projected into ker A1
        assert cascade([(A1, b1), (np.vstack([A1, 2.0 * A1]), np.array([1.0, 2.0]))], 3, "toy") == (None, None)
    with pytest.warns(UserWarning, match="toy, level 1"):  # the same as a middle level, above a posture
        assert cascade([(A1, b1), (np.vstack([A1, 2.0 * A1]), np.array([1.0, 2.0])), (np.eye(3), np.zeros(3))],
                       3, "toy") == (None, None)
    with pytest.warns(UserWarning, match="toy, level 2"):  # levels 0-1 decide all three: level 2 is not met
        assert cascade([(A1, b1), (A2, b2), (np.eye(3)[:1], np.ones(1)), (np.eye(3), np.zeros(3))],
                       3, "toy") == (None, None)
    with pytest.warns(UserWarning, match="toy, level 1"):  # one row cannot decide the two directions A1 leaves
        assert cascade([(A1, b1), (A2[:1], b2[:1])], 3, "toy") == (None, None)


def test_a_rank_drop_is_nan_with_a_warning(monkeypatch):
    """At an algorithmic singularity the closed form is undefined: the reference says so (NaN, a warning naming
    the robot and partition), so the run's metric reads NaN instead of a number."""
    import rnsqp.sim.mujoco_reference as mr

    system = rnsqp.load("space-arm7")
    ref = MujocoReactionless(system, system.partition("base"), 40.0, lambda t: 1.0)
    d = system.make_mujoco_data(system.keyframe())
    mujoco.mj_forward(system.mj_model, d)
    assert np.all(np.isfinite(ref.qacc(d)))
    monkeypatch.setattr(mr, "RANK_RTOL", 1.0)  # every singular value but none passes: rank 0 < 6
    with pytest.warns(UserWarning, match="space-arm7.*base"):
        assert np.all(np.isnan(ref.qacc(d)))


# ---- Eq. 37 (S5, fixed base B): the end-link law from MuJoCo's matrices -------------------------------
# one run per path and per controller by default (a S5 second costs ~10 s here); the other two are slow
@pytest.mark.parametrize("name,controller", [
    ("endlink-osf", "qp"), ("endlink-osf-near-singular", "closed-form"),
    pytest.param("endlink-osf", "closed-form", marks=pytest.mark.slow),
    pytest.param("endlink-osf-near-singular", "qp", marks=pytest.mark.slow),
])
def test_endlink_plan_equals_the_mujoco_eq37(name, controller):
    """Both RNS controllers' plans are Eq. 37's joint acceleration as MuJoCo's own M, bias and Jacobians give
    it (point on the path, passive p4 torque-free, nothing in ker M_Am). The hand starts at rest while the
    force ramps up: over 1 s the law's |ddθ| reaches rad/s² (not a comparison of zeros). The only row that binds
    is the contact's unilateral row, on the first tick or two, where the ramp's normal force is still 0 (measured:
    t = 0, and 1 ms on near-singular closed-form): the bound is the force the law itself prescribes there, so it
    moves nothing and the plan is the unconstrained law on those ticks too (measured 1.8e-23 .. 2.3e-12)."""
    m = _run(name, controller, 1.0).metrics
    assert m[f"{METRIC}_ticks"] + m[f"{METRIC}_binding_ticks"] == m["ticks"] == 1000
    assert m[f"{METRIC}_ticks"] >= 990  # the contact's unilateral row binds at most on the first ticks
    assert m["mujoco_closed_form_ddq_norm_max"] > 1.0
    assert m[f"{METRIC}_max"] <= AGREE
    assert set(m["binding_ticks"]) <= {"hand:unilateral:upper"}
    assert m[f"{METRIC}_binding_ticks"] == 0 or m[f"{METRIC}_binding_max"] <= AGREE


def test_endlink_reference_tells_a_wrong_gain_apart():
    """Not vacuous: the Eq. 37 reference with the hand's kp or the normal kd 1 % off disagrees with the plan
    far beyond the tolerance (measured 5e-4 and 1e-5 relative over 1 s)."""
    from rnsqp.sims import endlink as S
    from rnsqp.sim.mujoco_reference_contact import MujocoEndLinkPoint

    spec = S.PATHS["inner"]
    setup = SCENARIOS["endlink-osf"].build("qp")

    def certificate(kp=S.KP, kd_normal=S.KD_NORMAL):
        return ReferenceCertificate(MujocoEndLinkPoint(
            setup.system, S.HAND, S.LINK_A, ["p4"], 3, S.hand_path(spec), S.force_ramp(), spec.center3, S.AXIS,
            spec.hand_radius, kp, S.KD, kd_normal))

    good, bad_kp, bad_kdn = setup.certificates[0], certificate(kp=1.01 * S.KP), certificate(kd_normal=1.01 * S.KD_NORMAL)
    gaps = _gaps(setup, good, {"kp": bad_kp, "kd_normal": bad_kdn})
    assert gaps["kp"] > 1e3 * AGREE and gaps["kd_normal"] > 1e2 * AGREE, gaps


def test_endlink_coupling_inertia_matches_pinocchio():
    """Two independent builds of M_Am — MuJoCo's bodies summed here (world axes) and Pinocchio's change of
    coordinates to A (rnsqp.endlink, A's axes) — are one matrix at random states of the planar arm:
    ``M_Am^pin = blockdiag(R_A^T, R_A^T) M_Am^mj`` to 1e-12 relative (round-off of a sum over 4 bodies; a wrong
    inertia, e.g. the rotational part left out, shows at 1e-2), rank 3 (A's in-plane wrench). Its kernel is e_a1
    (B is the massless world: with A held, a1 moves nothing that has mass), whatever the masses: in the closed
    loop the kernel row of the reference just says ddθ_a1 = 0, so this value check is what tests the sum."""
    from rnsqp.endlink import EndLinkModel
    from rnsqp.sim.mujoco_reference_contact import MujocoEndLinkPoint
    from rnsqp.sims import endlink as S

    spec = S.PATHS["inner"]
    system = S.scenario_system(spec)
    ref = MujocoEndLinkPoint(system, S.HAND, S.LINK_A, ["p4"], 3, S.hand_path(spec), S.force_ramp(), spec.center3,
                             S.AXIS, spec.hand_radius, S.KP, S.KD, S.KD_NORMAL)
    model = EndLinkModel(system, S.LINK_A)
    rng = np.random.default_rng(2)
    link = system.mj_model.body(S.LINK_A).id
    for _ in range(5):
        d = mujoco.MjData(system.mj_model)
        d.qpos[:] = rng.uniform(-2.0, 2.0, system.mj_model.nq)
        d.qvel[:] = rng.uniform(-1.0, 1.0, system.nv)
        mujoco.mj_forward(system.mj_model, d)
        M_mj = ref.coupling_inertia(d)
        st = system.state_from_mujoco(d)
        M_pin = model.dynamics(st.q, st.v).M_Am
        assert np.max(np.abs(_in_link_axes(d, link, M_mj) - M_pin)) <= 1e-12 * np.max(np.abs(M_pin))
        s, k = _kernel(M_mj)
        assert np.sum(s > 1e-9 * s[0]) == 3 and abs(abs(k[0]) - 1.0) <= 1e-12  # rank 3, kernel e_a1


def _kernel(A):
    _, s, vt = np.linalg.svd(A)
    return s, vt[-1]


# ---- Eq. 41 with the imposed foot moment (S6, planar stance foot) --------------------------------------
@pytest.mark.parametrize("name,controller", [
    ("balance-sagittal", "qp"), ("balance-frontal", "closed-form"),
    pytest.param("balance-sagittal", "closed-form", marks=pytest.mark.slow),
    pytest.param("balance-frontal", "qp", marks=pytest.mark.slow),
])
def test_balance_plan_equals_the_mujoco_eq41(name, controller):
    """Both balance controllers' joint accelerations are ``M_fm^+ (F_ref - dM_fm/dt dθ) + P_fm a`` with M_fm
    and its rate from MuJoCo's ``mj_fullM`` and the posture's PD from MuJoCo's joint state, on every tick of the
    first second (the push ramps in from 0.3 s; |ddθ| reaches 24 rad/s² on balance-sagittal). Tolerance: 1e-8 as above; the
    difference quotient's truncation and round-off (~1e-10) stay below it."""
    m = _run(name, controller, 1.0).metrics
    assert m[f"{METRIC}_ticks"] + m[f"{METRIC}_binding_ticks"] == m["ticks"] == 1000
    assert m["mujoco_closed_form_ddq_norm_max"] > 1.0
    assert m[f"{METRIC}_max"] <= AGREE


def test_balance_reference_tells_a_wrong_input_apart():
    """Not vacuous: the Eq. 41 reference with the posture's kp or the imposed moment 1 % off disagrees with
    the plan far beyond the tolerance."""
    from rnsqp.sim.mujoco_reference_contact import MujocoFootBalance
    from rnsqp.sims import balance as B

    setup = B.build_push(B.SAGITTAL, "qp", 11.0)
    good = setup.certificates[0]
    balance, p = setup.context.parts.balance, setup.system.partition("foot-moment")
    bad_kp = ReferenceCertificate(MujocoFootBalance(setup.system, p, balance.imposed_at, 1.01 * B.POSTURE_KP, B.POSTURE_KD))
    bad_F = ReferenceCertificate(MujocoFootBalance(setup.system, p, lambda t: 1.01 * balance.imposed_at(t),
                                                   B.POSTURE_KP, B.POSTURE_KD))
    gaps = _gaps(setup, good, {"kp": bad_kp, "F_ref": bad_F})
    assert min(gaps.values()) > 1e3 * AGREE, gaps


# ---- lift-leg's two phases (S6 balance-frontal-liftleg) ---------------------------------------------------------
@pytest.mark.parametrize("controller,duration", [
    ("closed-form", 2.0), ("qp", 2.0), pytest.param("qp", 4.8, marks=pytest.mark.slow)])  # 4.8 s: the full run
def test_liftleg_plans_equal_the_mujoco_cascade_of_their_phase(controller, duration):
    """balance-frontal-liftleg's plans are, on every tick, the MuJoCo cascade of the phase they were made in (read
    from each Command): in double support (until ~1.4 s at the nominal 6 N) both soles held / F_ref / posture from
    MuJoCo's sole Jacobians and rates, M and its central difference; in single support F_ref / lifted-sole height /
    posture. Both phases occur in the run and no tick is left out. Tolerance: module doc (S6 lift-leg).

    The binding ticks (16 in the first 2 s, double support, 1.017-1.032 s, as the load leaves the right sole
    before the lift) bind only that sole's contact-force rows: its whole wrench at 0 (unilateral, friction, CoP,
    13 ticks), then its friction edge (3). The double-support law decides the acceleration without the forces
    (both soles held, F_ref, posture: a square system over the 7 coordinates), the forces enter only the
    equations of motion, and the left sole's wrench still meets them: so the rows move only the forces and the
    plan must be the unconstrained law there as well (measured 4.8e-14, both controllers)."""
    m = _run("balance-frontal-liftleg", controller, duration).metrics
    assert m["phase_switches"][0][1] == "single" and m["phase_switches"][0][0] > 0.1  # double support first
    assert m[f"{METRIC}_not_compared_ticks"] == 0
    assert m[f"{METRIC}_ticks"] + m[f"{METRIC}_binding_ticks"] == m["ticks"] == round(duration * 1e3)
    assert m[f"{METRIC}_ticks"] > 900 and m["mujoco_closed_form_ddq_norm_max"] > 1.0
    assert m[f"{METRIC}_max"] <= AGREE
    kinds = {label.split(":")[-2].rstrip("+-xy") for label in m["binding_ticks"]}
    assert all(label.startswith("contact:sole:") for label in m["binding_ticks"]) and kinds <= {"unilateral", "friction", "cop"}
    assert m[f"{METRIC}_binding_ticks"] == 0 or m[f"{METRIC}_binding_max"] <= AGREE


def test_liftleg_reference_tells_a_wrong_gain_apart():
    """Not vacuous: with the posture's kp, the sole row's kp or the imposed moment 1 % off, the single-support
    reference disagrees with the plan far beyond the tolerance; with the imposed moment or the soles' drift damping
    kd 1 % off, so does the double-support one; each level of both cascades is seen (2 s at the nominal push: double
    support, then single from ~1.4 s). The phase matters: the single-support law compared on every tick, double
    support's included, is O(1) away. And a physical fact of double support: the two soles (3 rows each in
    the frontal plane) and the foot moment (1 row) decide all 7 coordinates, so the posture level has no motion
    left and its gain cannot change the plan (1 % off reads round-off, as the plan itself)."""
    from rnsqp.sim.mujoco_reference_contact import MujocoDoubleSupportBalance, MujocoLiftedSoleBalance
    from rnsqp.sims import balance as B

    setup = B.build_push(B.LIFTLEG, "qp", B.LIFTLEG.nominal_push_N)
    good = setup.certificates[0]
    law, ds = good.laws["single"], good.laws["double"]
    p = setup.system.partition("foot-moment")

    def single(kp=1.0, sole_kp=1.0, F=1.0, phases=("single",)):
        return ReferenceCertificate(MujocoLiftedSoleBalance(
            setup.system, p, lambda t: F * law.imposed(t), kp * law.kp, law.kd,
            "l_sole_center", law.lift, sole_kp * law.sole_kp, law.sole_kd), phases=phases)

    def double(kp=1.0, F=1.0, kd=1.0):
        return ReferenceCertificate(MujocoDoubleSupportBalance(
            setup.system, p, lambda t: F * ds.imposed(t), kp * ds.kp, ds.kd, ["sole_center", "l_sole_center"],
            kd * ds.contact_kd), phases=("double",))

    gaps = _gaps(setup, good, {"kp": single(kp=1.01), "sole_kp": single(sole_kp=1.01), "F_ref": single(F=1.01),
                               "every phase": single(phases=None), "double F_ref": double(F=1.01),
                               "double kd": double(kd=1.01), "double posture kp": double(kp=1.01)}, duration=2.0)
    assert good.metrics()[f"{METRIC}_ticks"] > 900
    assert gaps.pop("double posture kp") <= AGREE, gaps
    assert min(gaps.values()) > 1e3 * AGREE, gaps


def test_liftleg_hold_plans_equal_the_mujoco_cascade():
    """A push beyond one sole's reach (12 N): after double support the plans are the hold cascade F_ref / the
    unloaded left sole's y, z and roll rows held on the floor (PD plus the integral of MuJoCo's own pose error
    since the hold began, integrated by the reference) / posture, from MuJoCo's site Jacobians, rates and pose;
    agreement within the tolerance on the hold ticks, and the same reference with the sole rows' kp or ki 1 % off,
    or without the integral, is far away."""
    from rnsqp.sim.mujoco_reference_contact import MujocoLiftedSoleBalance
    from rnsqp.sims import balance as B

    setup = B.build_push(B.LIFTLEG, "qp", 12.0)
    good = setup.certificates[0]
    hold = good.laws["hold"]

    def held(sole_kp=1.0, ki=1.0):
        return ReferenceCertificate(MujocoLiftedSoleBalance(
            setup.system, setup.system.partition("foot-moment"), hold.imposed, hold.kp, hold.kd, "l_sole_center",
            None, sole_kp * hold.sole_kp, hold.sole_kd, rows=tuple(hold.rows), ki=ki * hold.ki,
            period=hold.period), phases=("hold",))

    mine = held()
    gaps = _gaps(setup, good, {"mine": mine, "sole_kp": held(sole_kp=1.01), "ki": held(ki=1.01),
                               "no integral": held(ki=0.0)})
    print(f"hold: {mine.metrics()[f'{METRIC}_ticks']} ticks, {mine.metrics()[f'{METRIC}_max']:.2e}; wrong inputs {gaps}")
    assert mine.metrics()[f"{METRIC}_ticks"] > 300 and mine.metrics()[f"{METRIC}_max"] <= AGREE
    gaps.pop("mine")
    assert min(gaps.values()) > 1e3 * AGREE, gaps


# ---- Eq. 30 (S4, upper body on a flexible base): the compensation law from MuJoCo's matrices ------------------
@pytest.mark.parametrize("name,controller", [
    ("upper-body", "qp"), ("upper-body", "closed-form"), ("upper-body-torso", "qp"),
    pytest.param("upper-body-torso", "closed-form", marks=pytest.mark.slow),
    pytest.param("upper-body", "qp-balance", marks=pytest.mark.slow),
    pytest.param("upper-body-torso", "qp-no-balance", marks=pytest.mark.slow),
])
def test_compensation_plan_equals_the_mujoco_eq30(name, controller):
    """The plans (QP, and the closed form's own) are Eq. 30 with the task arm's hand law as MuJoCo's M, bias, hand
    Jacobian and its rate give it, on every tick of the first second (the reach accelerates from 0.1 s: |q̈|
    reaches 6 rad/s² with the left arm, 13 with the torso and the static balance). The robot file has no joint or
    torque limits, so nothing binds and every tick is compared. Tolerance: the module doc's 1e-8 (here cond M
    <= 1.1e5 over the run, M_bb 1.02, J_r 3.3, M_bc 2.6: cond * eps <= 2.4e-11; measured 2.3e-13 .. 6.5e-13)."""
    m = _run(name, controller, 1.0).metrics
    assert m[f"{METRIC}_ticks"] == m["ticks"] == 1000 and m[f"{METRIC}_binding_ticks"] == 0
    assert m["mujoco_closed_form_ddq_norm_max"] > 1.0
    assert m[f"{METRIC}_max"] <= AGREE


def _compensation_variant(setup, partition: str, **change):
    """The setup's MuJoCo Eq. 30 reference with some of its parameters changed, as a second certificate."""
    from rnsqp.sim.mujoco_reference_upper import MujocoCompensation

    law = setup.certificates[0].law
    args = dict(site=setup.system.mj_model.site(law.site).name, path=law.path, kp=law.kp, kd=law.kd, G=law.G,
                task_posture=law.pd["r"], comp_posture=law.pd["c"], hold=law.pd["h"], balance=law.balance)
    args.update(change)
    return ReferenceCertificate(MujocoCompensation(setup.system, setup.system.partition(partition), **args))


def test_compensation_reference_tells_a_wrong_gain_apart():
    """Not vacuous: the Eq. 30 reference with G_c or the hand's kp 1 % off disagrees with the plan far beyond the
    tolerance (measured 9e-5 and 1.8e-4 relative over 1 s)."""
    from rnsqp.sims import upper_body as U

    setup = U.build("upper-body", "qp")
    good = setup.certificates[0]
    bad_G = _compensation_variant(setup, "compensate-left", G=1.01 * good.law.G)
    bad_kp = _compensation_variant(setup, "compensate-left", kp=1.01 * U.HAND_KP)
    gaps = _gaps(setup, good, {"G_c": bad_G, "kp": bad_kp})
    assert min(gaps.values()) > 1e3 * AGREE, gaps


def test_compensation_reference_checks_the_static_balance():
    """upper-body-torso's static balance (CoM x, y held inside ker M_bc) is part of what is certified: the
    reference with the balance's kp 1 % off disagrees far beyond the tolerance (measured 1.3e-4), and without
    the balance it is O(1) away (measured 1.06)."""
    import dataclasses

    from rnsqp.sims import upper_body as U

    setup = U.build("upper-body-torso", "qp")
    good = setup.certificates[0]
    bal = good.law.balance
    bad_kp = _compensation_variant(setup, "compensate-left-torso", balance=dataclasses.replace(bal, kp=1.01 * bal.kp))
    without = _compensation_variant(setup, "compensate-left-torso", balance=None)
    gaps = _gaps(setup, good, {"kp": bad_kp, "without": without})
    assert gaps["kp"] > 1e3 * AGREE and gaps["without"] > 0.1, gaps


# ---- Eq. 37 for a free B (S7, cleaning): the end-link law with the foot held by the floor, from MuJoCo's matrices ---
@pytest.mark.parametrize("name,controller", [
    ("cleaning", "qp"), ("cleaning-balance", "closed-form"),
    pytest.param("cleaning", "closed-form", marks=pytest.mark.slow),
    pytest.param("cleaning-balance", "qp", marks=pytest.mark.slow),
])
def test_cleaning_plan_equals_the_mujoco_eq37_free_base(name, controller):
    """Both controllers' plans (all 13 rows: the foot's motion is the law's too) are Eq. 37's acceleration for a free
    B as MuJoCo's M, bias, site and body Jacobians and their rates give it (the free-joint and U-joint rows of the
    EoM with the foot wrench and the 1-5 N wall force, the foot still, the hand's line, roll and wall rows, and
    the RNS row: K_N's damping, or cleaning-balance's CoP-centring CoM row), on every tick of the first second
    (the force ramps over 0.3 s, the line starts at 0.5 s; |q̈| reaches 19 rad/s² as the soles settle). Nothing
    binds in either plan, so every tick is compared. Tolerance: the module doc's 1e-8 (the reference's equilibrated
    19 x 19 system has cond <= 135 and M_Am <= 2e2; the plans' side: cond M <= 3.7e5, the closed form's own 8 x 8
    multiplier system 1.3e6-1.6e6, ~3.5e-10 relative; measured 1.2e-11 .. 1.6e-11 for qp, 1.3e-10 .. 1.4e-10 for
    closed-form over 1 s, 7.8e-12 .. 1.1e-10 over 3 s)."""
    m = _run(name, controller, 1.0).metrics
    assert m[f"{METRIC}_ticks"] == m["ticks"] == 1000 and m[f"{METRIC}_binding_ticks"] == 0
    assert m["mujoco_closed_form_ddq_norm_max"] > 1.0
    assert m[f"{METRIC}_max"] <= AGREE


def _free_base_variant(setup, wrench: bool = False, **change):
    """The setup's MuJoCo free-B Eq. 37 reference with some of its parameters changed, as a second certificate
    (``wrench``: its :class:`WrenchCertificate`, the multipliers' comparison, instead of the q̈ one)."""
    import dataclasses

    from rnsqp.sim.mujoco_reference_cleaning import MujocoEndLinkFreeBase, WrenchCertificate

    law = setup.certificates[0].law
    hand = dataclasses.replace(law.hand, **change.pop("hand", {}))
    args = dict(null_damping=law.null_damping, balance=law.balance, force=law.force, kd_foot=law.kd_foot,
                friction=law.friction, pad=law.pad)
    args.update(change)
    foot = setup.system.mj_model.site(law.foot).name
    other = MujocoEndLinkFreeBase(setup.system, foot, passive=law.passive, hand=hand, **args)
    return WrenchCertificate(other, setup.certificates[1].contacts) if wrench else ReferenceCertificate(other)


class _Scaled:
    """A reference ``sample(t)`` with its value scaled (a wrong input)."""

    def __init__(self, ref, k):
        self.ref, self.k = ref, k

    def sample(self, t):
        p, v, a = self.ref.sample(t)
        return self.k * np.asarray(p), v, a


def test_cleaning_reference_tells_a_wrong_gain_apart():
    """Not vacuous: the free-B Eq. 37 reference with K_N, the hand's kp or kd or the foot's kd 1 % off disagrees
    with the plan far beyond the tolerance over the first second (measured 5.5e-2, 2.2e-4, 1.2e-3, 5.6e-2; the normal
    kd 1.5e-3, the roll kd 2.0e-3). The wall force is not among them, by physics: the
    ball's force passes through the U-joint centre (no torque on the passive rows) and the free foot wrench F_B
    takes it up in the base rows, so f_n moves F_B and the torques, not q̈ — the reference with f_n 1 % off still
    agrees to round-off (a force applied at the wrong point or in the passive rows would break that)."""
    from rnsqp.sims import cleaning as S

    setup = S.build("qp")
    good = setup.certificates[0]
    bad = {"K_N": _free_base_variant(setup, null_damping=1.01 * S.NULL_DAMPING),
           "kp": _free_base_variant(setup, hand=dict(kp=1.01 * S.KP_HAND)),
           "kd": _free_base_variant(setup, hand=dict(kd=1.01 * S.KD_HAND)),
           "kd_foot": _free_base_variant(setup, kd_foot=1.01 * S.KD_FOOT),
           "kd_normal": _free_base_variant(setup, hand=dict(kd_normal=1.01 * good.law.hand.kd_normal)),
           "kd_turn": _free_base_variant(setup, hand=dict(kd_turn=1.01 * good.law.hand.kd_turn))}
    f_n = _free_base_variant(setup, force=_Scaled(good.law.force, 1.01))
    gaps = _gaps(setup, good, {**bad, "f_n": f_n})
    assert all(gaps[k] > 1e3 * AGREE for k in bad), gaps
    assert gaps["f_n"] <= AGREE, gaps


def test_cleaning_balance_reference_checks_the_cop_row():
    """cleaning-balance's RNS row is part of what is certified: the reference with the CoP row's kp 1 % off
    disagrees far beyond the tolerance (measured 6.6e-3; its kd 4.8e-3; here the wall force 1 % off shows too, 7.4e-3,
    through the balance point c*), and with K_N's damping instead of the balance row it is O(1) away (0.67)."""
    import dataclasses

    from rnsqp.sims import cleaning as S

    setup = S.build("qp", balance=True)
    good = setup.certificates[0]
    bad_kp = _free_base_variant(setup, balance=dataclasses.replace(good.law.balance, kp=1.01 * S.KP_COM))
    bad_kd = _free_base_variant(setup, balance=dataclasses.replace(good.law.balance, kd=1.01 * S.KD_COM))
    f_n = _free_base_variant(setup, force=_Scaled(good.law.force, 1.01))
    damped = _free_base_variant(setup, balance=None, null_damping=S.NULL_DAMPING)
    gaps = _gaps(setup, good, {"kp": bad_kp, "kd": bad_kd, "f_n": f_n, "damped": damped})
    assert min(gaps["kp"], gaps["kd"], gaps["f_n"]) > 1e3 * AGREE and gaps["damped"] > 1e-2, gaps


def test_free_base_coupling_inertia_matches_pinocchio():
    """Two independent builds of the cleaning robot's M_Am (A = the hand, B = the free foot) — MuJoCo's M and A's
    body Jacobian here (world axes), Pinocchio's change to end-link coordinates in rnsqp.endlink (A's axes) — are
    one matrix at random states: ``M_Am^pin = blockdiag(R_A^T, R_A^T) M_Am^mj`` to 1e-13 relative (two solves with
    the 6 x 6 free-joint columns of A's Jacobian; measured 5e-16 .. 1.3e-15, M itself is not inverted; a wrong
    transport shows at O(1): J_Ab^-T left out 0.24-0.45, M_bθ alone 1.0-1.3); rank 6 over the 7 joints (smallest
    singular value 6e-3 of 2), so ker M_Am is one direction (the RNS w.r.t. the hand)."""
    from rnsqp.endlink import EndLinkModel
    from rnsqp.sims import cleaning as S

    setup = S.build("qp")
    system, ref = setup.system, setup.certificates[0].law
    model = EndLinkModel(system, S.LINK_A)
    rng = np.random.default_rng(3)
    link = system.mj_model.body(S.LINK_A).id
    for _ in range(5):
        d = system.make_mujoco_data(system.keyframe())
        d.qpos[7:] += rng.uniform(-0.5, 0.5, system.mj_model.nq - 7)
        d.qvel[:] = rng.uniform(-1.0, 1.0, system.nv)
        mujoco.mj_forward(system.mj_model, d)
        M = np.zeros((system.nv, system.nv))
        mujoco.mj_fullM(system.mj_model, d, M)
        M_mj = ref.coupling_inertia(d, M)
        st = system.state_from_mujoco(d)
        M_pin = model.dynamics(st.q, st.v).M_Am
        assert np.max(np.abs(_in_link_axes(d, link, M_mj) - M_pin)) <= 1e-13 * np.max(np.abs(M_pin))
        s, k = _kernel(M_mj)
        assert np.sum(s > 1e-9 * s[0]) == 6 and np.linalg.norm(M_mj @ k) <= 1e-12 * s[0]


# ---- the pad hand (hand="pad"): friction fed forward, the pad kept flat (PadTilt), the spin PD -------------------
@pytest.mark.parametrize("name,controller", [
    ("cleaning", "qp"), ("cleaning", "closed-form"),
    pytest.param("cleaning-balance", "qp", marks=pytest.mark.slow),
    pytest.param("cleaning-balance", "closed-form", marks=pytest.mark.slow),
])
def test_cleaning_pad_plan_equals_the_mujoco_eq37_free_base(name, controller):
    """The pad hand's plans are the free-B Eq. 37 acceleration of its stack from MuJoCo (21 rows: the EoM's free-joint
    and U-joint rows with the wall's force ``f_n (n - mu u_t / sqrt(|u_t|² + v_s²))`` at the pad centre and the pad's
    moments m, the foot still, the line, the spin PD, the pad's normal row, its two tilt rows, the RNS row), and
    their contact multipliers (F_B, f_n, m) are the reference's, on every tick of the first second. The pad's CoP
    rows (|m1| <= a2 f_n, |m2| <= a1 f_n) are inequalities: nothing binds in the plan, and the reference's CoP stays
    at <= 0.51 of the half-size (measured 0.505 on cleaning, 0.509 on cleaning-balance), so the equality system is the
    law on every tick. Tolerance: the module doc's 1e-8 — the reference's equilibrated 21 x 21 system has cond <= 100
    (138 on cleaning-balance), the plans' side cond M <= 5.5e5 and the closed form's 8 x 8 multiplier system
    <= 375, cond * eps <= 1.2e-10; measured q̈ 2.2e-13 (qp) / 2.0e-13 (closed-form), multipliers 3.3e-13 / 1.2e-12
    (1.5e-13 / 1.6e-13 and 3.6e-13 / 1.1e-12 on cleaning-balance); over 3 s 1.1e-13 .. 1.9e-13 and <= 2.5e-12."""
    from rnsqp.sim.mujoco_reference_cleaning import WRENCH

    m = SCENARIOS[name].run(controller, duration=1.0, progress=False, hand="pad").metrics
    assert m[f"{METRIC}_ticks"] == m[f"{WRENCH}_ticks"] == m["ticks"] == 1000
    assert m[f"{METRIC}_binding_ticks"] == m[f"{WRENCH}_binding_ticks"] == 0
    assert m["mujoco_closed_form_ddq_norm_max"] > 1.0
    assert 0.1 < m["mujoco_closed_form_pad_cop_ratio_max"] < 0.9  # the CoP box: the pad tilts, its rows do not bind
    assert m[f"{METRIC}_max"] <= AGREE and m[f"{WRENCH}_max"] <= AGREE


def test_cleaning_pad_reference_tells_a_wrong_input_apart():
    """Not vacuous: on the pad hand the reference with the spin's kp or kd, the pad's tilt kd (0.2 /s instead of 0) or
    the hand's kp 1 % off disagrees in q̈ far beyond the tolerance over the first second (measured 2.2e-4, 2.9e-3,
    9.9e-3, 1.0e-3); with mu or f_n 1 % off, or no friction, it disagrees in the multipliers (2.1e-4, 7.7e-4, 2.1e-2).
    Those three do not move q̈, by kinematics: foot (6), line (2), spin, normal, tilt (2) and RNS rows fix all 13
    accelerations, and the EoM only decides F_B and m — so the q̈ comparison with them agrees to round-off (asserted:
    a reference whose friction leaked into a kinematic row would break it), and the multipliers' comparison
    (WrenchCertificate) is what certifies the friction fed forward on ``cleaning``."""
    import dataclasses

    from rnsqp.sim.mujoco_reference_cleaning import WRENCH
    from rnsqp.sims import cleaning as S

    setup = S.build("qp", hand="pad")
    good, good_w = setup.certificates
    law = good.law
    bad_q = {"kp_spin": _free_base_variant(setup, hand=dict(kp_turn=1.01 * S.KP_SPIN)),
             "kd_spin": _free_base_variant(setup, hand=dict(kd_turn=1.01 * S.KD_SPIN)),
             "kd_tilt": _free_base_variant(setup, pad=dataclasses.replace(law.pad, kd=0.2)),
             "kp": _free_base_variant(setup, hand=dict(kp=1.01 * S.KP_HAND))}
    forces = {"mu": dict(friction=dataclasses.replace(law.friction, mu=1.01 * S.MU_WALL)),
              "f_n": dict(force=_Scaled(law.force, 1.01)), "frictionless": dict(friction=None)}
    bad_w = {k: _free_base_variant(setup, wrench=True, **v) for k, v in forces.items()}
    same_q = {k: _free_base_variant(setup, **v) for k, v in forces.items()}
    setup.certificates = [good, good_w, *bad_q.values(), *bad_w.values(), *same_q.values()]
    setup.simulate("qp", 1.0)
    assert good.metrics()[f"{METRIC}_max"] <= AGREE and good_w.metrics()[f"{WRENCH}_max"] <= AGREE
    gaps = {k: c.metrics()[f"{METRIC}_max"] for k, c in bad_q.items()}
    gaps.update({k: c.metrics()[f"{WRENCH}_max"] for k, c in bad_w.items()})
    kinematic = {k: c.metrics()[f"{METRIC}_max"] for k, c in same_q.items()}
    assert all(g > 1e3 * AGREE for g in gaps.values()), gaps
    assert all(g <= AGREE for g in kinematic.values()), kinematic


def test_cleaning_balance_pad_reference_sees_the_friction_in_the_cop_row():
    """On cleaning-balance the pad's friction moves q̈ itself: the CoP-centring row's balance point c* takes the
    wall's expected force ``f_n d`` with the friction fed forward (the task's wrench), so the reference with mu 1 %
    off disagrees in q̈ (measured 4.1e-4 over 1 s, no friction 4.2e-2)."""
    import dataclasses

    from rnsqp.sims import cleaning as S

    setup = S.build("qp", balance=True, hand="pad")
    law = setup.certificates[0].law
    mu = _free_base_variant(setup, friction=dataclasses.replace(law.friction, mu=1.01 * S.MU_WALL))
    gaps = _gaps(setup, setup.certificates[0], {"mu": mu})
    assert gaps["mu"] > 1e3 * AGREE, gaps


def test_free_base_reference_refuses_what_it_does_not_cover():
    """Friction against the *measured* sliding velocity (a SlidingContact with mu > 0 and no planned velocity) is
    outside the free-B reference: asking for it is an error naming the robot and the wall contact."""
    from rnsqp.sim.mujoco_reference_cleaning import free_base_certificates
    from rnsqp.sims import cleaning as S
    from rnsqp.tasks.sliding_contact import SlidingContact

    setup = S.build("qp", hand="pad")
    law = setup.controller.closed_form
    wall = law.hand_contacts[0]
    measured = SlidingContact(wall.frame, wall.surface, mu=S.MU_WALL, name="wall", kd=wall.kd)
    assert free_base_certificates(setup.system, "endlink", law.foot, *law.hand_rows, wall, law.force, law.null,
                                  pad=law.hand_contacts[1])
    with pytest.raises(ValueError, match="cleaning-pad.*'wall'.*planned velocity"):
        free_base_certificates(setup.system, "endlink", law.foot, *law.hand_rows, measured, law.force, law.null,
                               pad=law.hand_contacts[1])
