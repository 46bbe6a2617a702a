"""S1 scenarios (sims/space.py), short closed-loop MuJoCo runs: the physical facts of issue 4.

Each run is 0.5–1 s of simulated time at 1 kHz (1–4 ms per tick: a few seconds of CPU).
"""

import math

import numpy as np
import pytest

import rnsqp
from rnsqp.laws.vector_field import ReactionlessPath
from rnsqp.rns import coupling, reactionless_vector_field
from rnsqp.sims import space
from rnsqp.sims.registry import SCENARIOS


@pytest.fixture(scope="module")
def arm7():
    return {c: SCENARIOS["space-arm7"].run(c, duration=1.0, progress=False) for c in ("qp", "none")}


def test_space_arm7_reactionless_keeps_the_base_still(arm7):
    qp, none = arm7["qp"].metrics, arm7["none"].metrics
    print(f"\nbase attitude max: qp {qp['base_attitude_max_deg']:.2e} deg, none {none['base_attitude_max_deg']:.2e} deg; "
          f"tool reach qp {qp['ee_reach_max_m'] * 1e3:.2f} mm, none {none['ee_reach_max_m'] * 1e3:.2f} mm")
    assert qp["scenario"] == "space-arm7" and qp["rns_dim_full"] == 1 and qp["rns_dim_orientation"] == 4
    for m in (qp, none):
        assert m["nan_ticks"] == 0 and m["infeasible_ticks"] == 0
    # issue target 1e-3 deg; measured ~1e-8 deg in 1 s (RK4 at 1 ms + zero-order hold), so a wide margin
    assert qp["base_attitude_max_deg"] < 1e-3
    # the claim's target (jobs/claims.py): 100x less than `none`, which makes the same tool motion (next test)
    # without the RNS. Its rotation is physical, not round-off: the arm (170 kg) moves its mass ~3 mm at a ~1.5 m
    # lever, and the base (1200 kg m^2 + the arm's ~400) turns by ~170 * 1.5 * 3e-3 / 1600 rad ~ 0.03 deg
    # (measured 0.02 deg in 1 s), ~6e5 x qp's
    assert none["base_attitude_max_deg"] >= 100 * qp["base_attitude_max_deg"]


def test_space_arm7_both_controllers_make_the_same_tool_motion(arm7):
    """Like with like: both runs' tools (MuJoCo's site) follow the reactionless path, the integral curve of
    Eq. 13 from home with the base held (kinematics only, the scenario's ``ReactionlessPath``).

    qp follows it through the joint-velocity loop dtheta' = KV (b n_bm - dtheta), a first-order lag of
    tau = 1/KV = 25 ms along the path: its tool trails the path's tool by ~tau |v_tool| (second order,
    tau^2 |a_tool| ~ 1e-8 m, is negligible); 1.5 tau max|v_tool| leaves room for n_bm turning during the lag.
    none tracks the path's tool position with its acceleration fed forward at the first level: left are
    the zero-order hold (~dt^2 |da/dt|) and the spline (1e-6 m/s^2), ~1e-8 m; 1e-5 m is still < 1/100 of
    qp's lag. The claim's target for both is 1 mm (of a 6 mm motion here, 19 mm over the full run)."""
    qp, none = arm7["qp"], arm7["none"]
    setup = SCENARIOS["space-arm7"].build("qp")
    tau = 1.0 / qp.metrics["kv_per_s"]
    v_max = max(np.linalg.norm(setup.context.sample(t)[1]) for t in qp.t[::10])
    e_qp, e_none = qp.metrics["tool_path_error_max_m"], none.metrics["tool_path_error_max_m"]
    print(f"\ntool vs reactionless path: qp {e_qp * 1e3:.3f} mm (lag bound tau v_max {tau * v_max * 1e3:.3f} mm), "
          f"none {e_none * 1e3:.2e} mm")
    assert e_qp <= 1.5 * tau * v_max and e_qp <= 1e-3
    assert e_none <= 1e-5
    # the same motion, not a still tool: both reach the path's distance from the start within qp's lag
    reach = max(np.linalg.norm(setup.context.sample(t)[0] - setup.context.sample(0.0)[0]) for t in qp.t[::10])
    assert reach > 5e-3
    for m in (qp.metrics, none.metrics):
        assert abs(m["ee_reach_max_m"] - reach) <= 1.5 * tau * v_max


def test_the_reactionless_path_through_home_cannot_take_the_tool_10_cm_away():
    """Why space-arm7 does not claim issue 4's 0.10 m: with the full base partition the RNS is 1-D and ~99 %
    wrist roll j7, which turns the tool about its own axis (the tool site is on it); only the other joints'
    components (norm 0.03) move it. Followed both ways from home until a joint reaches its limit (j7 either
    way), the reactionless path keeps the tool within ~2 cm of its start (kinematics: RK4 at 10 ms, checked
    every 10 ms of unit-speed path, i.e. every 0.01 rad of joint motion, ~0.1 mm of tool motion)."""
    system = rnsqp.load("space-arm7")
    p, st = system.partition("base"), system.keyframe()
    lo, hi = system.q_lower[list(p.active)], system.q_upper[list(p.active)]
    hint = space.initial_direction(system, p, "space-arm7")
    M_bm = coupling(system.dynamics(st.q, st.v), p, with_derivative=False).M_bm
    assert abs(hint @ reactionless_vector_field(M_bm)) > 0.99  # ~99 % j7
    reach = {}
    for sign in (1.0, -1.0):
        path = ReactionlessPath(system, p, lambda t: 1.0, "tool", st, initial=sign * hint, h=0.01)
        x0, t, far = path.sample(0.0)[0], 0.0, 0.0
        while np.all((path.theta(t) >= lo) & (path.theta(t) <= hi)):
            far, t = max(far, np.linalg.norm(path.sample(t)[0] - x0)), t + 0.01
        reach[sign] = (t, far)
    print("\n" + "; ".join(f"j7 {'de' if s > 0 else 'in'}creasing: {t:.2f} rad of path to a joint limit, tool at most "
                           f"{far * 1e3:.1f} mm from its start" for s, (t, far) in reach.items()))
    assert max(far for _, far in reach.values()) < 0.10


def test_space_arm7_qp_agrees_with_the_closed_form(arm7):
    # no inequality binds on this path: strict-priority QP = M^+(-dM dtheta) + P ddtheta_a; the QP solver's
    # equality accuracy is ~1e-12 relative, measured 1e-14 (of the run's largest |q̈_CF|); 1e-8 is issue 3's bound
    m = arm7["qp"].metrics
    assert not m["binding_ticks"]
    assert m["qp_vs_closed_form_max"] is not None and m["qp_vs_closed_form_max"] < 1e-8


def test_space_arm7_closed_form_controller_is_reactionless_too():
    m = SCENARIOS["space-arm7"].run("closed-form", duration=0.5, progress=False).metrics
    assert m["nan_ticks"] == 0 and m["base_attitude_max_deg"] < 1e-3


def test_space_ets7_orientation_rns_keeps_the_attitude():
    m = SCENARIOS["space-ets7"].run("qp", duration=1.0, progress=False).metrics
    print(f"\nets7: base attitude max {m['base_attitude_max_deg']:.2e} deg, tool travel {m['ee_travel_m']:.3f} m")
    assert m["rns_dim_orientation"] == 3 and m["rns_dim_full"] == 0
    assert m["nan_ticks"] == 0
    # orientation-only RNS: attitude kept (measured ~2e-6 deg in 1 s; target 1e-3) while the tool moves
    # centimetres (the base translates: its linear rows are not in the partition)
    assert m["base_attitude_max_deg"] < 1e-3
    assert m["ee_travel_m"] > 0.02
    assert m["qp_vs_closed_form_max"] < 1e-8


def test_space_attitude_error_is_removed():
    run = SCENARIOS["space-attitude"].run("qp", duration=1.0, progress=False)
    m = run.metrics
    err = run.log["attitude_error_deg"]
    print(f"\nattitude error {err[0]:.3f} -> {err[-1]:.4f} deg in 1 s")
    assert math.isclose(m["attitude_error_initial_deg"], 1.0, rel_tol=1e-9)
    # critically damped PD at 4 rad/s: e(1 s) = (1 + 4) e^-4 = 9% of e0 in the ideal loop; > 50% decrease
    # leaves room for the coupling with the null-space motion and the zero-order hold
    assert err[-1] < 0.5 * err[0]
    assert np.all(np.diff(err[::50]) < 0)  # monotone (sampled every 50 ms): no overshoot in the critically damped loop
    assert m["qp_vs_closed_form_max"] < 1e-8
