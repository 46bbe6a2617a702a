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

Issue 11's "the RNS end-link formulation stays bounded" is therefore a strict xfail naming the measured
values; a bound would need damped rows (as ``damping=`` for S1–S4's tasks), which EndLinkRNS lacks.
~12 s of CPU (the runs stop at MuJoCo's first NaN, ~1.7 s of simulated time).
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


def run_line(controller: str):
    system = line_system()
    path, surf = OutAndBack(), Plane(np.zeros(3), N)
    ctrl, _ = S.make_controller(system, None, controller, path=path, surf=surf)
    sid = mujoco.mj_name2id(system.mj_model, mujoco.mjtObj.mjOBJ_SITE, S.HAND)
    bid = mujoco.mj_name2id(system.mj_model, mujoco.mjtObj.mjOBJ_BODY, S.LINK_A)

    def on_tick(t, state, command, data):
        J = system.dynamics(state.q, state.v).frame_jacobian(S.HAND)[[0, 2]][:, list(system.actuated)]
        return {"hand_pos": data.site_xpos[sid].copy(), "hand_ref": path.sample(t)[0],
                "p4_reach": float(np.linalg.norm(data.xpos[bid])) / P4_REACH,
                "sigma_min": float(np.linalg.svd(J, compute_uv=False)[-1])}

    return simulate(system, ctrl, DURATION, state=start_state(system), on_tick=on_tick, progress=False,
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
    }


@pytest.fixture(scope="module")
def runs():
    out = {c: summary(run_line(c)) for c in ("qp", "osf")}
    for c, r in out.items():
        print(f"\n{c}: " + ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in r.items()))
    return out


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


@pytest.mark.xfail(strict=True, reason="issue 11: measured qp |tau| past 10x the static bound at 1.446 s (p4 at "
                   "99.83 % of its reach), MuJoCo NaN at 1.644 s; OSF alike (1.437 s, NaN at 1.756 s). The exact rows are singular where the "
                   "fixed-base Jacobian is; EndLinkRNS has no damped variant")
def test_rns_end_link_stays_bounded_through_the_singularity(runs):
    r = runs["qp"]
    assert r["nan_at_s"] is None and r["tau_peak"] <= 10 * TAU_STATIC
