"""S5's kinematic singularity (issue 11): the hand driven along a line to the stretched arm and beyond, MuJoCo closed loop.

The path (built here on sims/endlink.py's controllers, docs/singularities.md "Kinematic singularity of the
end-link"): the frictionless plane through the shoulder along link 1 (20 deg above +x; the RNS controller
holds a1 there, docs/systems/S5-endlink.md), the hand pressing 5 N on it from the arm's side while its
reference runs out along the line from 0.90 m to 1.10 m (the hand's full reach, 0.40 + 0.35 + 0.30 + 0.05 m)
and back, minimum jerk, 1.5 s each way after the 0.5 s force ramp. The end-link starts along the surface
normal and p4 is passive and unregulated (Fig. 9), so the actuated links reach full stretch — p4 at
1.05 m from the shoulder, the kinematic singularity of the hand's task — at r = sqrt(1.05² − 0.05²) =
1.0488 m: the reference crosses it at t = 1.46 s and asks for 5 cm more along the direction the
stretched arm has lost.

Physical facts checked, for the RNS end-link controller (``qp``) and OSF alike:

* below the singular zone (p4 within 93 % of its reach, sigma_min of the hand's Jacobian >= 0.12 m)
  both track the line to 1 mm with torques within the static bound 2 F_ref (r + 0.05 m) <= 11 N·m
  (the 5 N press at a lever of at most 1.10 m, doubled for the motion: the reference accelerates at
  most 5.77 x 0.2 / 1.5² = 0.51 m/s²);
* the path reaches the singularity: p4's reach exceeds 99.5 %, and the torque first passes 10x the static
  bound there (measured: qp at 1.446 s, p4 at 99.83 %; OSF at 1.437 s, 99.65 %), not elsewhere;
* neither stays bounded there: the rows both formulations solve hold the fixed-base Jacobian
  (Eq. 34 with F_B as the base's Lagrange multiplier is that Jacobian, tests/test_sims_endlink.py
  checks it to 1e-10), so when the reference asks for the lost direction the exact inverse gives
  ddθ ~ a/sigma_min: the torque passes 100x the static bound and MuJoCo goes unstable (NaN: qp at
  1.644 s, OSF at 1.756 s; the peaks before it, 4e9 and 1e10 N·m, only say "unbounded").

With the hand task damped (``EndLinkRNS(damping=DAMPING, damping_zone=DAMPING_ZONE)``, tasks/endlink_rns.py:
damped least squares on the reference's share of the rows' right-hand side, by the singular values s of the
rows over the actuated joints' accelerations the passive joint's dynamics and the contact leave free) the
RNS controller stays bounded through the same out-and-back (issue 11), checked on the whole 4 s (out, back,
0.5 s at rest):

* no NaN; the damping stops the arm short of the stretch (p4 below 99.5 % of its reach, sigma_min of the
  hand's Jacobian above 0.05 m; the exact rows drive it to 99.9 % and 0.017 m);
* peaks within bounds derived before the run: |τ| <= 10 x the static bound (the level the exact runs pass
  at the stretch), |ddθ| <= the static bound's acceleration of the arm at rest at the start,
  TAU_STATIC ||(M^-1)_aa|| = 403 rad/s² (p4 free), |dθ| <= 10 x the reference's peak hand speed over
  sigma_min at p4's 93 % (0.25 m/s / 0.17 m);
* tracking within 1 mm below the singular zone (p4 below 93 % of its reach), as the exact rows; past it the
  hand lags (the damping trades tracking for boundedness: the error is reported, not bounded).

The choice, DAMPING = 0.5 m and DAMPING_ZONE = 0.08 m (docs/singularities.md has the measured neighbours): the
zone's edge is the rows' singular value at the start (s = 0.0885 m at 86 % of p4's reach, 0.058 m at 93 %, ~0
at the stretch) less 10 %, so that the damping has the whole outward stretch to slow the arm, while at 93 %
(s ~ 0.06 m) lam (1 - s / eps)^2 is 6 % of lam, ~0.03 m, fading ~20 % of the reference's share at that edge
only (measured: 0.36 mm there, the issue's 1 mm holds). lam bounds the joint
acceleration the reference asks beyond the braking one by |r_ref| / (2 lam(s)), |r_ref| <= a_ref + kd v_ref +
kp (R1 - R_SINGULAR) = 0.5 + 10 + 20.5 = 31 m/s² in the singular zone; at s = 0.025 m, where the exact
torque reaches its static bound, that must stay within the static bound's 403 rad/s²: lam >= 0.08 m.
Measured, 0.1 m still reaches the stretch and diverges, 0.2-0.7 m stay bounded: 0.5 m. A constant damping
that bounds the run costs the tracking below the zone (lam = 0.1 m: 35.7 mm before 93 %); a steeper onset,
lam^2 (1 - (s/eps)^2), excites the passive end-link and diverges.
~12 s of CPU for the exact runs (they stop at MuJoCo's first NaN, ~1.7 s of simulated time); the damped run
(4 s, ~10 s) is marked slow.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from rnsqp.sim.loop import simulate
from rnsqp.sim.variant import model_variant
from rnsqp.sims import endlink as S
from rnsqp.system import State, System, robot_path
from rnsqp.tasks.sliding_contact import Plane
from rnsqp.trajectory import MinJerkLine

ALPHA = math.radians(20.0)  # link 1's angle above +x (a1 = -ALPHA about +y)
U = np.array([math.cos(ALPHA), 0.0, math.sin(ALPHA)])  # the line's direction
N = np.array([-math.sin(ALPHA), 0.0, math.cos(ALPHA)])  # the surface normal, toward the arm
R0, R1 = 0.90, 1.10  # m, the hand's reference runs r = R0 -> R1 -> R0 along U
T_OUT = 1.5  # s, each way
END_LINK = 0.05  # m, p4 to the hand centre
P4_REACH = 0.40 + 0.35 + 0.30  # m
R_SINGULAR = math.sqrt(P4_REACH**2 - END_LINK**2)  # the hand's r at p4's full reach, end-link along the normal
DURATION = 2.0  # s: past the reference's peak (2.0 s); the runs stop earlier at MuJoCo's first NaN
TAU_STATIC = 2 * S.F_REF * (R1 + END_LINK)  # N·m (module doc)
DAMPING, DAMPING_ZONE = 0.5, 0.08  # m: the hand task's damped least squares (module doc)
DAMPED_DURATION = S.T_RAMP + 2 * T_OUT + 0.5  # s: out, back and 0.5 s at rest
V_REF_MAX = 1.875 * (R1 - R0) / T_OUT  # m/s: the minimum-jerk line's peak speed


class OutAndBack:
    """The hand centre's reference: R0 -> R1 -> R0 along U, minimum jerk, T_OUT each way from t0."""

    def __init__(self, t0: float = S.T_RAMP):
        self.out = MinJerkLine(R0 * U, R1 * U, T_OUT, t0)
        self.back = MinJerkLine(R1 * U, R0 * U, T_OUT, t0 + T_OUT)

    def sample(self, t: float):
        return (self.out if t <= self.back.t0 else self.back).sample(t)


def line_system() -> System:
    """endlink-planar with its wall replaced by a frictionless box whose face carries the line (offset by the sphere)."""
    mid = 0.9 * U - N * (S.SPHERE_RADIUS + 0.02)
    geom = (f'<geom name="surface" type="box" size="0.5 0.2 0.02" pos="{mid[0]} 0 {mid[2]}" zaxis="{N[0]} 0 {N[2]}" '
            'contype="1" conaffinity="1" condim="1" priority="1" friction="0 0 0" solref="0.005 1"/>')
    return System(model_variant(robot_path(S.ROBOT), {"wall": geom}), partition="endlink", name=S.ROBOT)


def start_state(system: System) -> State:
    """At rest, a1 = -ALPHA, hand centre at R0 U, end-link along -N (Newton on p4's position and the end-link angle)."""
    p4, ang = R0 * U + END_LINK * N, math.atan2(-N[2], -N[0])
    q = np.array([-ALPHA, -0.8, -1.2, 0.5])  # the elbow on the arm's (N) side
    for _ in range(50):
        d = system.dynamics(q, np.zeros(system.nv))
        M = d.frame_placement(S.LINK_A)
        e = np.r_[(p4 - M.translation)[[0, 2]], math.remainder(ang - math.atan2(M.rotation[2, 0], M.rotation[0, 0]), 2 * math.pi)]
        if np.linalg.norm(e) < 1e-12:
            return State(q=np.remainder(q + math.pi, 2 * math.pi) - math.pi, v=np.zeros(system.nv))
        J = d.frame_jacobian(S.LINK_A)[[0, 2, 4]][:, 1:]
        J[2] *= -1.0  # the x-z angle turns against the y axis
        q[1:] += np.linalg.solve(J, e)
    raise RuntimeError(f"start_state: inverse kinematics did not converge (residual {np.linalg.norm(e):.2e})")


def run_line(controller: str, damping: float = 0.0, damping_zone: float | None = None, duration: float = DURATION):
    system = line_system()
    path, surf = OutAndBack(), Plane(np.zeros(3), N)
    ctrl, _ = S.make_controller(system, None, controller, path=path, surf=surf, damping=damping,
                                damping_zone=damping_zone)
    sid = mujoco.mj_name2id(system.mj_model, mujoco.mjtObj.mjOBJ_SITE, S.HAND)
    bid = mujoco.mj_name2id(system.mj_model, mujoco.mjtObj.mjOBJ_BODY, S.LINK_A)

    def on_tick(t, state, command, data):
        J = system.dynamics(state.q, state.v).frame_jacobian(S.HAND)[[0, 2]][:, list(system.actuated)]
        return {"hand_pos": data.site_xpos[sid].copy(), "hand_ref": path.sample(t)[0],
                "p4_reach": float(np.linalg.norm(data.xpos[bid])) / P4_REACH,
                "sigma_min": float(np.linalg.svd(J, compute_uv=False)[-1])}

    return simulate(system, ctrl, duration, state=start_state(system), on_tick=on_tick, progress=False,
                    controller_name=controller)


def summary(run) -> dict:
    """Peaks up to the run's end (MuJoCo's first NaN): before p4 first reaches 93 % of its reach (nominal) and all."""
    lg = run.log
    act = list(run.system.actuated)
    # MuJoCo answers an unstable step by resetting its data (time 0, qpos0: the arm straight): the run ends at
    # the first tick with a non-finite value or a time that goes back
    bad = ~(np.isfinite(lg["tau"]).all(axis=1) & np.isfinite(lg["qacc"]).all(axis=1) & np.isfinite(lg["p4_reach"]))
    bad[1:] |= np.diff(run.t) <= 0
    end = int(np.argmax(bad)) if bad.any() else len(run.t)
    ok = np.arange(len(run.t)) < end
    nominal = ok & (np.arange(len(run.t)) < np.argmax(lg["p4_reach"] >= 0.93))  # before p4 first reaches 93 %
    tau, qd, qdd = np.abs(lg["tau"]), np.abs(lg["v"][:, act]), np.abs(lg["qacc"][:, act])
    err = np.linalg.norm(lg["hand_pos"] - lg["hand_ref"], axis=1)
    big = np.flatnonzero(ok & (tau.max(axis=1) > 10 * TAU_STATIC))
    return {
        "nan_at_s": float(run.t[end - 1]) if end < len(run.t) else None,
        "reach_max": float(np.max(lg["p4_reach"][ok])), "sigma_min_m": float(np.min(lg["sigma_min"][ok])),
        "nominal_sigma_min_m": float(np.min(lg["sigma_min"][nominal])),
        "nominal_path_error_max_mm": 1e3 * float(np.max(err[nominal])),
        "nominal_tau_peak": float(tau[nominal].max()), "nominal_speed_peak": float(qd[nominal].max()),
        "nominal_acc_peak": float(qdd[nominal].max()),
        "tau_peak": float(tau[ok].max()), "speed_peak": float(qd[ok].max()), "acc_peak": float(qdd[ok].max()),
        "tau_10x_at_s": float(run.t[big[0]]) if big.size else None,
        "reach_at_10x": float(lg["p4_reach"][big[0]]) if big.size else None,
        "path_error_max_mm": 1e3 * float(np.max(err[ok])), "path_error_max_at_s": float(run.t[ok][np.argmax(err[ok])]),
        **{f"path_error_at_{t:g}s_mm": 1e3 * float(err[min(np.searchsorted(run.t, t), end - 1)])
           for t in (S.T_RAMP + 0.96, S.T_RAMP + T_OUT, S.T_RAMP + 2 * T_OUT, DAMPED_DURATION - 0.01)},
    }


def _print(label: str, r: dict) -> None:
    print(f"\n{label}: " + ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in r.items()))


@pytest.fixture(scope="module")
def runs():
    out = {c: summary(run_line(c)) for c in ("qp", "osf")}
    for c, r in out.items():
        _print(c, r)
    return out


@pytest.fixture(scope="module")
def damped():
    r = summary(run_line("qp", DAMPING, DAMPING_ZONE, DAMPED_DURATION))
    _print(f"qp damped (lam {DAMPING} m, zone {DAMPING_ZONE} m)", r)
    return r


def arm_acceleration_bound() -> float:
    """rad/s²: the largest actuated joint acceleration the static torque bound gives the arm at rest at the
    start (p4 free: the actuated block of M^-1), TAU_STATIC ||(M^-1)_aa||_2."""
    system = line_system()
    st = start_state(system)
    a = list(system.actuated)
    Mi = np.linalg.inv(system.dynamics(st.q, st.v).M)
    return TAU_STATIC * float(np.linalg.norm(Mi[np.ix_(a, a)], 2))


def test_the_line_crosses_full_stretch():
    # the geometry the module doc states: the reference's peak lies beyond p4's reach with the end-link normal
    assert R_SINGULAR == pytest.approx(1.0488, abs=1e-4) and R1 > R_SINGULAR
    assert OutAndBack().sample(S.T_RAMP + T_OUT)[0] @ U == pytest.approx(R1)


@pytest.mark.parametrize("controller", ["qp", "osf"])
def test_both_track_below_the_singular_zone(runs, controller):
    r = runs[controller]
    assert r["nominal_sigma_min_m"] > 0.1  # well away from the singularity (0.23 m at the start)
    assert r["nominal_path_error_max_mm"] < 1.0  # the 1 mm (measured ~0.02 mm: the contact's penetration)
    assert r["nominal_tau_peak"] <= TAU_STATIC  # measured ~6 N·m


@pytest.mark.parametrize("controller", ["qp", "osf"])
def test_the_path_reaches_the_singularity_and_neither_stays_bounded(runs, controller):
    r = runs[controller]
    assert r["reach_max"] > 0.995  # p4 at full stretch
    # exact inverse at a lost direction: torques beyond 100x the static bound, then MuJoCo's NaN
    assert r["tau_peak"] > 100 * TAU_STATIC, r
    assert r["nan_at_s"] is not None and r["nan_at_s"] > S.T_RAMP + 0.9, r  # not before the singular zone
    assert r["reach_at_10x"] > 0.99, r  # the torque grows at the stretch (measured 0.9983 qp, 0.9965 osf)


def test_the_exact_rows_do_not_stay_bounded(runs):
    # the record of issue 11's undamped run (measured: |tau| past 10x the static bound at 1.446 s, p4 at 99.83 %
    # of its reach, MuJoCo NaN at 1.644 s): the exact rows are singular where the fixed-base Jacobian is
    r = runs["qp"]
    assert r["nan_at_s"] is not None and r["tau_peak"] > 10 * TAU_STATIC, r


@pytest.mark.slow
def test_rns_end_link_stays_bounded_through_the_singularity_with_damping(damped):
    r = damped
    assert r["nan_at_s"] is None, r  # the whole out-and-back and the rest, no NaN
    # the damping stops the arm short of the stretch (the exact rows: 99.9 %, sigma_min 0.017 m)
    assert r["reach_max"] < 0.995 and r["sigma_min_m"] > 0.05, r
    # peaks within bounds derived before the run (module doc); measured ~20 N·m, ~135 rad/s², ~6 rad/s
    assert r["tau_peak"] <= 10 * TAU_STATIC, r
    assert r["acc_peak"] <= arm_acceleration_bound(), r
    assert r["speed_peak"] <= 10 * V_REF_MAX / r["nominal_sigma_min_m"], r


@pytest.mark.slow
def test_damping_keeps_the_tracking_below_the_singular_zone(damped):
    # below p4's 93 % the zone's lam (1 - s / eps)^2 is <= 6 % of lam (0.03 m at 93 %): the issue's 1 mm holds
    # (measured ~0.4 mm; the exact rows 0.03 mm); past it the hand lags (reported in docs/singularities.md)
    assert damped["nominal_sigma_min_m"] > 0.1 and damped["nominal_path_error_max_mm"] < 1.0, damped
    assert damped["nominal_tau_peak"] <= TAU_STATIC, damped


def test_damping_is_opt_in_and_checked():
    from rnsqp.task import TaskError
    from rnsqp.tasks.endlink_rns import EndLinkRNS

    assert EndLinkRNS("hand", np.zeros(3), U[None, :]).damping == 0.0  # default: the exact rows
    with pytest.raises(TaskError, match="damping"):
        EndLinkRNS("hand", np.zeros(3), U[None, :], damping=-0.1)
    with pytest.raises(TaskError, match="damping_zone"):
        EndLinkRNS("hand", np.zeros(3), U[None, :], damping=0.1, damping_zone=0.0)


def test_damping_leaves_the_rows_and_fades_only_the_reference():
    """On one tick near the stretch: A unchanged (the null space left to lower levels), b moved by exactly
    ``(I - F) r_ref``, and the zone's factor 0 where s >= eps (b then exact)."""
    system = line_system()
    path, surf = OutAndBack(), Plane(np.zeros(3), N)
    ctrls = [S.make_controller(system, None, "qp", path=path, surf=surf, damping=lam, damping_zone=DAMPING_ZONE)[0]
             for lam in (0.0, DAMPING)]
    st = start_state(system)
    ctx = ctrls[0].context(st)
    exact, damped_task = (next(t for t in c.stack.tasks if t.name == "hand_path") for c in ctrls)
    r0, r1 = exact.rows(ctx), damped_task.rows(ctx)
    assert np.array_equal(r0.A, r1.A)
    s = damped_task.last_singular_values
    assert s.shape == (1,) and 0.08 < s[0] < 0.1  # at the start: 0.0885 m, outside the zone
    assert np.array_equal(r0.b, r1.b)  # factor exactly 0 outside the zone
    assert damped_task.damping_factors(np.array([0.0]))[0] == pytest.approx(1.0)  # at the singularity: all of r_ref
    f = damped_task.damping_factors(np.array([0.03]))[0]  # inside the zone: lam (1 - 3/8)^2 = 0.195 m
    assert f == pytest.approx(0.195**2 / (0.03**2 + 0.195**2), rel=1e-3)
