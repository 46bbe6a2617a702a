"""S7 (sims/cleaning.py): a humanoid wiping a wall — the certificate of Eq. 37 and short MuJoCo runs.

Runs are 0.3–1.2 s of simulated time at 1 kHz (~6 ms a tick here: a few seconds of CPU each); the full
runs (3 s) are the scenario's (`rnsqp run cleaning`).
"""

import numpy as np
import pytest

import rnsqp
from rnsqp.sims import cleaning as C

SCENARIO = {sc.name: sc for sc in C.SCENARIOS}


# 1.2 s: force ramp (0-0.3 s), hold, then 0.7 s of the 2 s line (the hand moves 7 mm); one run per fixture,
# so that no test's setup exceeds one run (~10 s of CPU)
@pytest.fixture(scope="module")
def plain():
    return SCENARIO["cleaning"].run("qp", duration=1.2, progress=False)


@pytest.fixture(scope="module")
def balance():
    return SCENARIO["cleaning-balance"].run("qp", duration=1.2, progress=False)


def test_the_ball_hand_is_the_robot_file_and_the_pad_a_copy_with_another_hand(rng):
    # the ball is the file as is; the pad changes only the hand's contact geometry: inertia and bias agree with
    # robots/cleaning.xml to round-off (the same bodies and joints; 1e-12 relative is Pinocchio's own
    # repeatability), and the ball touches the wall at home (its centre one radius from the face, to 1e-6 m:
    # the keyframe's own precision is ~1e-7 m)
    orig, ball, pad = rnsqp.load("cleaning"), C.scenario_system("ball"), C.scenario_system("pad")
    assert ball.mj_model.nbody == orig.mj_model.nbody and ball.mj_model.ngeom == orig.mj_model.ngeom
    assert (orig.nq, orig.nv, orig.nu) == (pad.nq, pad.nv, pad.nu)
    assert pad.mj_model.ngeom == orig.mj_model.ngeom + 4  # the ball -> a box and four contact spheres
    for _ in range(3):
        st = orig.random_state(rng)
        d0, d1 = orig.dynamics(st.q, st.v), pad.dynamics(st.q, st.v)
        np.testing.assert_allclose(d1.M, d0.M, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(d1.h, d0.h, rtol=1e-12, atol=1e-12)
    st = ball.keyframe()
    centre = ball.dynamics(st.q, st.v).frame_placement("ball_center").translation
    assert C.wall_plane(ball).gap(centre) == pytest.approx(C.BALL_RADIUS, abs=1e-6)
    gid = ball.mj_model.geom("hand_ball").id
    assert ball.mj_model.geom_size[gid][0] == C.BALL_RADIUS  # the controller's ball is the file's
    with pytest.raises(ValueError, match="hand must be one of"):
        C.scenario_system("sphere")


@pytest.mark.parametrize("balance", [False, True], ids=["cleaning", "cleaning-balance"])
def test_qp_equals_eq37_with_the_lagrange_multiplier_foot_force(balance, rng):
    # Issue 3's certificate for S7: at states with no inequality binding the strict-priority QP's q̈ equals
    # Eq. 37 (pseudoinverse, end-link coordinates, F_B and the hand's free acceleration as the Lagrange
    # multipliers of the foot constraint and the torque-free U-joint), with ddθ_a from the lowest level
    # (null-space damping, or s n for the balance row). Measured ~1e-10 (the passive U-joint's 3e-5 kg m²
    # against the 7 kg body makes the systems ill-conditioned); 1e-8 is the bound.
    setup = C.build("qp", balance=balance)
    s, ctrl = setup.system, setup.controller
    for k in range(3):
        st = s.keyframe()
        q, v = st.q.copy(), np.zeros(s.nv)
        q[7:] += rng.uniform(-0.003, 0.003, 7)  # near the reference: the PD stays moderate, no limit binds
        v[6:] = 0.05 * rng.normal(size=7)
        cmd = ctrl.step(rnsqp.State(q, v, t=0.32 + 0.05 * k))
        assert not cmd.binding and all(status == "ok" for _, status, _ in cmd.status), (cmd.binding, cmd.status)
        assert cmd.closed_form_diff < 1e-8
        sol = setup.controller.closed_form.last
        # the law's multipliers are the QP's contact forces (same tolerance reasoning, forces ~70 N)
        np.testing.assert_allclose(sol.F_B, cmd.forces["foot"], rtol=0, atol=1e-8 * 70)
        assert sol.hand_forces[0] == pytest.approx(cmd.forces["wall"][0], abs=1e-9)
        assert np.abs(sol.tau_passive).max() < 1e-10  # Eq. 38 on the U-joint: torque-free by construction
        # Eq. 38's torques are the QP's (torques ~1 N·m; q̈ and forces agree to ~1e-10 relative)
        np.testing.assert_allclose(sol.tau, cmd.tau, rtol=0, atol=1e-7)


def test_cleaning_tracks_the_line_and_the_force(plain):
    m = plain.metrics
    print(f"\ncleaning 1.2 s: path {m['path_error_rms_mm']:.3f} mm rms, force {m['force_error_rms_N']:.4f} N rms, "
          f"travel {m['hand_travel_z_mm']:.2f} mm, foot tilt {m['foot_tilt_max_deg']:.3f} deg, CoP x {m['cop_x_mm']:.1f} mm")
    assert m["scenario"] == "cleaning" and m["nan_ticks"] == 0 and m["infeasible_ticks"] == 0
    # the targets (measured over 3 s: 0.06 mm and 0.009 N): MuJoCo's ball centre and contact force
    assert m["path_error_rms_mm"] < 1.0
    assert m["force_error_rms_N"] < 0.5
    # the hand really went down: at 1.2 s the minimum-jerk line is at 30 mm * s(0.35) = 7.1 mm; 1 mm is the
    # path-error target
    assert m["hand_travel_z_mm"] == pytest.approx(30 * (10 * 0.35**3 - 15 * 0.35**4 + 6 * 0.35**5), abs=1.0)
    # the foot stays flat on the floor (MuJoCo's foot attitude; 0.5 deg is the S6 tilt target) and the
    # CoP stays inside the sole with margin (the wall pushes it ~28 mm toward the heel of the 47.5 mm half-sole)
    assert m["foot_tilt_max_deg"] < 0.5
    assert m["cop_margin_min_mm"] > 5.0
    # the closed form runs beside the QP on every tick: with nothing binding they agree to issue 3's 1e-8 of the
    # run's largest |q̈_CF| (the runner's qp_vs_closed_form_max; measured ~1e-10 over the full 3 s: the passive
    # U-joint's 3e-5 kg m² against the 7 kg body makes the closed form's solve ill-conditioned)
    assert not m["binding_ticks"]
    assert m["qp_vs_closed_form_max"] < 1e-8


def test_balance_centres_the_cop(plain, balance):
    # the RNS w.r.t. the hand, given to foot pitch balance, moves the CoM forward until the foot's CoP is
    # centred; without it the wall's push keeps the CoP ~28 mm behind the sole centre. The CoM PD is critically
    # damped at 4 rad/s: at 0.9 s after the ramp it has done 1 - (1 + 3.6) e^-3.6 = 87 % of its way, so the
    # CoP offset must be below half of the plain run's; the hand tasks are not disturbed (same targets)
    p, bal = plain.metrics, balance.metrics
    print(f"\nCoP x: cleaning {p['cop_x_mm']:.1f} mm, cleaning-balance {bal['cop_x_mm']:.1f} mm")
    assert abs(p["cop_x_mm"]) > 20.0
    assert abs(bal["cop_x_mm"]) < 0.5 * abs(p["cop_x_mm"])
    assert bal["path_error_rms_mm"] < 1.0 and bal["force_error_rms_N"] < 0.5
    assert bal["foot_tilt_max_deg"] < 0.5 and bal["nan_ticks"] == 0
    assert bal["qp_vs_closed_form_max"] < 1e-8


def test_closed_form_controller_sends_eq38_torques():
    # Eq. 37 + Eq. 38 in closed loop: the same task performance over the force ramp and the start of the line;
    # Eq. 38's torque equals the actuated EoM rows' torque at the law's accelerations and forces (round-off)
    m = SCENARIO["cleaning"].run("closed-form", duration=0.8, progress=False).metrics
    print(f"\nclosed-form 0.8 s: path {m['path_error_rms_mm']:.3f} mm, force {m['force_error_rms_N']:.4f} N, "
          f"Eq. 38 vs EoM rows {m['eq38_vs_eom_max_Nm']:.1e} N m")
    assert m["nan_ticks"] == 0
    assert m["eq38_vs_eom_max_Nm"] < 1e-9
    assert m["path_error_rms_mm"] < 1.0 and m["force_error_rms_N"] < 0.5


def test_a_hand_sphere_beyond_the_u_joint_tips_the_passive_wrist_over():
    # why the robot's hand is a ball: with a sphere 0.036 m beyond the U-joint centre (the file's hand before), the wall's
    # force turns the passive wrist (a pinned link in compression, ~77 rad/s divergence). In 0.3 s w2 moves by
    # more than 0.3 rad (measured ~1 rad and a fall at 0.31 s); the ball hand moves it ~0.01 rad in that time
    run = C.run_sphere_check(duration=0.3)
    print(f"\nsphere hand: w2 excursion {run.metrics['w2_excursion_max_rad']:.2f} rad in {run.metrics['duration_s']:.2f} s")
    assert run.metrics["w2_excursion_max_rad"] > 0.3
