"""S6 balance scenarios (sims/balance.py), short closed-loop MuJoCo runs: the physical facts of issue 5.

A push of P newtons on the back (sagittal) or the left shoulder (frontal), raised-cosine rise over 0.5 s from
t = 0.3 s, held, and released at t = 2.3 s. The controller reads only MuJoCo's state; the centre of pressure is
measured from MuJoCo's contact forces. A 1 kHz tick costs 1.5-3 ms: the sagittal recovery run (4.8 s) is the
longest test; runs of a robot that falls stop at the first tick beyond 0.5 deg of foot tilt.
"""

import math

import numpy as np
import pytest

import rnsqp
from rnsqp.controller import Controller
from rnsqp.laws.balance import GRAVITY, FallGuard, support_edges, total_mass
from rnsqp.rns import coupling
from rnsqp.sim.disturbance import SitePush
from rnsqp.sim.loop import simulate
from rnsqp.trajectory import ForcePulse
from rnsqp.sims import balance as b
from rnsqp.sims.balance_monitors import BoxSoleMonitor
from rnsqp.tasks import Posture, Reactionless


def pure_eq41_drift(plant: b.Plant, push_N: float, duration: float = 0.6) -> dict:
    """Eq. 41 alone (F_ref = 0, posture below) under a step push: the coupling momentum grows at mu.

    Returns the coupling momentum at the end, the integral of the push's mu (from the model), and the foot tilt.
    """
    system = rnsqp.load(plant.robot)
    p = system.partition("foot-moment")
    posture = Posture(kp=b.POSTURE_KP, kd=b.POSTURE_KD, name="posture")
    guard = FallGuard(system, plant.tilt_joint, b.GIVE_UP_DEG)
    ctrl = Controller(system, Reactionless(p, name="foot_moment") / posture, contacts=b.sole_contacts(plant.soles[:1]),
                      hooks=[guard])
    push = SitePush(system, plant.push_body, plant.push_site, ForcePulse(push_N, plant.push_dir, 0.0, b.PUSH_DURATION, 0.0))
    mon = BoxSoleMonitor(system, plant, push, b.Parts(ctrl, guard.bind(ctrl)), b.CONTACT_MIN_N, b.COP_FILTER_S)
    act = list(p.active)
    rows = []

    def on_tick(t, st, cmd, data):
        out = mon(t, st, cmd, data)
        dyn = system.dynamics(st.q, st.v)
        c = coupling(dyn, p)
        tau_e = dyn.frame_jacobian(plant.push_site)[:3].T @ push.push.force(t)
        mu = float(c.M_bm[0] @ np.linalg.solve(dyn.M[np.ix_(act, act)], tau_e[act]))
        rows.append((t, float(c.M_bm[0] @ st.v[act]), mu))
        return out

    simulate(system, ctrl, duration, state=b.settled_state(plant), disturbances=[push], on_tick=on_tick,
             progress=False, controller_name="eq41-only", log_every=10)
    t, L, mu = (np.array(x) for x in zip(*rows))
    return {"L_end": float(L[-1]), "L_predicted": float(np.trapezoid(mu, t)), "foot_tilt_max_deg": mon.tilt_max}


@pytest.fixture(scope="module")
def sagittal_qp():
    # the nominal push (11 N), full length: push and 2.5 s of recovery
    return b.trials(b.SAGITTAL).run("qp", b.SAGITTAL.nominal_push_N)


def test_standing_cop_is_the_com_projection_and_the_floor_carries_the_weight():
    # static stance, no push: MuJoCo's sole forces sum to m g and their CoP lies under the CoM. Tolerances:
    # 1 % of the weight and 1 mm (the soft contact settles in 0.3 s; residual motion is ~1e-5 m/s)
    run, oc = b.trials(b.SAGITTAL).run("qp", 0.0, duration=0.1)
    system = run.system
    weight = total_mass(system) * GRAVITY
    fn = run.log["sole_force_N"][-1].sum()
    assert fn == pytest.approx(weight, rel=0.01)
    com_x = run.log["com_u_m"][-1]  # u = x for the sagittal model, relative to the sole centre
    assert abs(run.log["cop_axis_m"][-1] - com_x) < 1e-3
    assert oc.survived and oc.foot_tilt_max_deg < 0.05


def test_pure_eq41_cannot_stand_a_continuous_push():
    # Eq. 41 alone (zero imposed foot moment, posture in the kernel) under a 5 N step on the back: the push adds
    # mu = M_fm M_m^-1 J_e^T F_e to the rate of the angular momentum about the foot axis whatever the lower
    # level does, so L grows like the integral of mu (computed from the model along the run; measured 0.68 vs
    # 0.79 N m s). 25 %: the model's mu assumes a fixed foot while MuJoCo's soft sole already rocks (0.2 deg).
    # Nothing in the stack brings L back: the robot keeps rotating about its sole
    d = pure_eq41_drift(b.SAGITTAL, 5.0, duration=0.4)
    print(f"\nEq. 41 only, 5 N: L(0.4 s) = {d['L_end']:.3f} N m s, integral of mu = {d['L_predicted']:.3f}, "
          f"tilt {d['foot_tilt_max_deg']:.3f} deg")
    assert d["L_predicted"] > 0.5
    assert d["L_end"] == pytest.approx(d["L_predicted"], rel=0.25)


def test_sagittal_qp_survives_and_recovers_from_a_push_that_fells_none(sagittal_qp):
    run, oc = sagittal_qp
    _, none = b.trials(b.SAGITTAL).run("none", b.SAGITTAL.nominal_push_N, abort=True)
    q = np.degrees(np.array([run.system.joint_positions(x)[run.system.actuated] for x in run.log["q"]]))
    print(f"\n11 N on the back: qp tilt max {oc.foot_tilt_max_deg:.3f} deg, CoP margin min {oc.cop_margin_min_m * 1e3:.1f} mm, "
          f"hip max {q[:, 1].max():.1f} deg, ankle min {q[:, 0].min():.1f} deg, final error {oc.joint_error_final_deg:.3f} deg; "
          f"none: tilt {none.foot_tilt_max_deg:.2f} deg (stopped at the 0.5 deg limit)")
    # the definition: foot flat within 0.5 deg; measured ~0.03 deg
    assert oc.survived and oc.foot_tilt_max_deg <= b.TILT_LIMIT_DEG
    # the CoP stays inside the sole: the law keeps the model's CoP 5 mm inside; measured 7 mm (filtered 10 ms)
    assert oc.cop_margin_min_m > 0.002
    # hip strategy: the hips bend forward and the ankles backward (kernel of M_fm), by degrees, not noise
    assert q[:, 1].max() > 5.0 and q[:, 0].min() < -3.0
    # recovery upright: every joint within 0.5 deg of home 2.5 s after the push (measured ~0.01 deg)
    assert oc.recovered
    # the stiff posture controller tips over under the same push
    assert not none.survived and none.foot_tilt_max_deg > b.TILT_LIMIT_DEG


def test_sagittal_qp_equals_the_closed_form_while_nothing_binds(sagittal_qp):
    # Eq. 41 + M_fm^+ F_ref with the posture acceleration as ddtheta_a is the strict-priority QP's answer when
    # no inequality binds (the law clips F_ref itself); measured 2.6e-14 of the run's largest |q̈_CF| over the full run, 1e-8 is issue 3's bound
    run, _ = sagittal_qp
    m = run.metrics
    assert not m["binding_ticks"], m["binding_ticks"]
    assert m["qp_vs_closed_form_max"] is not None and m["qp_vs_closed_form_max"] < 1e-8
    assert m["nan_ticks"] == 0 and m["infeasible_ticks"] == 0


def test_frontal_ankle_strategy_survives_a_push_that_fells_none():
    # 15 N towards -y at the shoulder, to the end of the push (2.3 s): the robot leans into the push (CoM towards
    # +y) and keeps the foot flat; the stiff posture controller tips over the sole's edge (stopped at 0.5 deg)
    P = b.FRONTAL.nominal_push_N
    run, oc = b.trials(b.FRONTAL).run("qp", P, duration=b.PUSH_T0 + b.PUSH_DURATION, log_every=10)
    _, none = b.trials(b.FRONTAL).run("none", P, abort=True)
    lean = -np.min(run.log["com_u_m"])  # u = -y: the CoM's largest move towards +y, into the push [m]
    print(f"\n15 N at the shoulder: qp tilt max {oc.foot_tilt_max_deg:.3f} deg, lean {lean * 1e3:.0f} mm; "
          f"none tilt {none.foot_tilt_max_deg:.2f} deg")
    assert oc.survived and oc.foot_tilt_max_deg <= b.TILT_LIMIT_DEG
    # static balance needs u_cop = u + P h / (m g) inside the 71.5 mm half-sole: P h/(m g) = 82 mm at 15 N, so the
    # CoM must move > 10 mm into the push; the lean limit is 59 mm
    assert lean > 0.010
    assert not none.survived


def test_liftleg_lifts_the_left_foot_when_the_push_persists():
    # the lift-leg rule: once |mu_hat| has stayed within LIFT_REACH of one sole's reach for PERSIST_S (the nominal
    # 6 N push: its rise is over), the CoM moves over the right sole on both soles, and once the left sole carries
    # < 10 % of the weight the left contact is released and the sole lifted, while the push still holds; from then
    # on the right sole carries the whole weight (1 N: the support polygon's contact threshold) and the right foot
    # stays flat (0.5 deg)
    run, oc = b.trials(b.LIFTLEG).run("qp", 6.0, duration=2.0, log_every=1)
    t_lift = next(t for t, ph in oc.switches if ph == "single")
    fn = np.asarray(run.log["sole_force_N"])
    after = run.t > t_lift + 0.1
    print(f"\nlift-leg: lift-off at {t_lift:.3f} s, left sole force after it max {fn[after, 1].max():.2f} N, "
          f"tilt max {oc.foot_tilt_max_deg:.3f} deg, switches {oc.switches}")
    assert "hold" not in [ph for _, ph in oc.switches]  # within one sole's reach: never the two-sole hold
    assert b.PUSH_T0 + b.PERSIST_S < t_lift < b.PUSH_T0 + b.PUSH_DURATION - b.PUSH_RAMP
    assert fn[after, 1].max() < b.CONTACT_MIN_N
    assert fn[after, 0].min() > 0.9 * total_mass(run.system) * GRAVITY
    assert oc.foot_tilt_max_deg <= b.TILT_LIMIT_DEG
    assert math.isfinite(oc.cop_margin_min_m)
    # single support: the three-level QP equals its hierarchical closed form (Eq. 41 + M_fm^+ F_ref, ddtheta_a the
    # lifted sole's row then the posture, each by pseudoinverse) while nothing binds; measured ~4e-13
    assert run.metrics["qp_vs_closed_form_max"] < 1e-8
    # what binds (13-16 ticks at the start of the CoM shift, in double support) are the soles' force rows only: no
    # joint or torque limit shapes the motion
    assert all(k.startswith("contact:") for k in run.metrics["binding_ticks"]), run.metrics["binding_ticks"]


def test_liftleg_holds_a_push_beyond_one_sole_on_both_feet():
    # 12 N at the shoulder is beyond what one sole holds (m g 65 mm / 0.3855 m = 11.8 N at best): no lift; once
    # the left sole unloads (< UNLOAD_N) the plan is the right sole alone with the left held on the floor
    # ("hold"), the CoM leans past the right sole's inner edge (-32.5 mm in u) over the left foot, and the right
    # foot stays flat (0.5 deg) to the end of the push's hold (2.0 s)
    run, oc = b.trials(b.LIFTLEG).run("qp", 12.0, duration=2.0, log_every=1)
    phases = {ph for _, ph in oc.switches}
    u = np.asarray(run.log["com_u_m"], float)
    print(f"\nlift-leg 12 N: switches {oc.switches[:4]}..., CoM u min {u.min() * 1e3:.1f} mm, tilt max "
          f"{oc.foot_tilt_max_deg:.3f} deg")
    assert "hold" in phases and not phases & {"single", "lift"}
    assert u.min() < -b.LIFTLEG.half
    assert oc.survived and oc.foot_tilt_max_deg <= b.TILT_LIMIT_DEG


def test_liftleg_double_support_spans_both_soles():
    # the lift-leg model's support along u (the CoM from the right sole centre, + towards the right, sign -1 about
    # x): one sole is [-32.5, 32.5] mm (0.065 m wide, Hoap2.proto); on two soles 0.078 m apart (the hips' spacing)
    # it spans from the right sole's outer edge (+32.5 mm) to the left sole's (-110.5 mm); the scenario pulls each
    # edge in by DS_INSET x 78 mm (0.3: 23.4 mm). Geometry: 1e-9 m
    system = rnsqp.load(b.LIFTLEG.robot)
    sites, widths = [s.site for s in b.LIFTLEG.soles], [s.width for s in b.LIFTLEG.soles]
    edges = support_edges(system, sites, widths, b.LIFTLEG.axis, b.LIFTLEG.sign)
    assert edges["single"] == pytest.approx((-0.0325, 0.0325), abs=1e-9)
    assert edges["double"] == pytest.approx((-0.1105, 0.0325), abs=1e-9)
    inset = support_edges(system, sites, widths, b.LIFTLEG.axis, b.LIFTLEG.sign, b.DS_INSET)["double"]
    assert inset == pytest.approx((-0.1105 + 0.3 * 0.078, 0.0325 - 0.3 * 0.078), abs=1e-9)


def test_liftleg_double_support_does_not_clip_the_home_stance():
    # standing on both soles the CoM is 39 mm inside the right sole's centre, beyond one sole's CoP range
    # (27.5 mm): clipped to the right sole, F_ref would impose >= 0.8 N m unpushed and the legs' parallel sway
    # (free on two soles with the left ankle) would run away; with both soles as the support the settled stance
    # asks no foot moment beyond the PD's (nothing clipped, |F_ref| below 1 % of that 0.8 N m)
    system = rnsqp.load(b.LIFTLEG.robot)
    parts = b.make_controller(b.LIFTLEG, "qp", system)
    ctx = parts.ctrl.context(b.settled_state(b.LIFTLEG))
    F = float(parts.balance(ctx)[0])
    mg = total_mass(system) * GRAVITY
    u = parts.balance.u
    assert u == pytest.approx(-0.039, abs=1e-3)
    single_hi = mg * (u + (b.LIFTLEG.half - b.COP_MARGIN))  # the largest F_ref a one-sole clip allows (< 0)
    assert single_hi < -0.8
    assert not parts.balance.clipped and abs(F) < 0.01 * 0.8


def test_the_push_is_a_sweep_parameter_in_magnitude_and_sign():
    """The planar balance scenarios take ``push_N`` [N] and ``push_sign`` (a sweep's [grid.params]): the
    sagittal push reversed (-1: towards -x, a pull at the back) at 5 N is what the site gets at the pulse's
    plateau, and the run's plant, so its metrics, figures and full-length bisection (the trials' key), carry
    the same push; a sign other than +-1 is refused naming the scenario."""
    from rnsqp.sims import balance as b
    from rnsqp.sims.registry import SCENARIOS

    assert SCENARIOS["balance-sagittal"].parameters == ("push_N", "push_sign")
    setup = b.pushed(b.SAGITTAL, "qp", 5.0, -1)
    (push,) = setup.disturbances
    force, _ = push.wrench(b.PUSH_T0 + b.PUSH_DURATION / 2)
    assert np.allclose(force, [-5.0, 0.0, 0.0], atol=1e-12)
    plant = setup.context.plant
    assert plant.nominal_push_N == 5.0 and b.trials(plant).key["push_direction"] == [-1.0, 0.0, 0.0]
    assert b.trials(plant).key != b.trials(b.SAGITTAL).key
    with pytest.raises(ValueError, match="balance-sagittal"):
        b.pushed(b.SAGITTAL, "qp", 5.0, 0.5)
