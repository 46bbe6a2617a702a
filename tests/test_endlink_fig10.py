"""Fig. 10's claim (issue 10): OSF's spurious link motion and joint-speed peaks near a kinematic singularity.

``endlink-osf-near-singular`` starts with the arm stretched and sweeps the semicircle inward: there OSF's
peak joint speed equals the RNS one within 3 % (docs/systems/S5-endlink.md). The claim shows when the
path *ends* at the stretched arm: the same semicircle run backward (``arrive`` below: from its inner end
out to where the scenario starts), the cylinder moved out by ``shift`` along the direction of p4 at that
end, so that the hand comes to rest with p4 at 99.52 % (shift 0) or 99.91 % (shift 4 mm) of its reach and
holds there 0.6 s (the 0.5 s hold plus the last, slow part of the minimum-jerk sweep).

Physical facts checked (MuJoCo closed loop, full 4 s, the scenario's controllers and gains):

* equal end-link performance (the paper's claim): every run tracks within the scenario's targets, path
  error rms <= 1 mm and force error rms <= 0.5 N (measured <= 0.02 mm and <= 0.02 N);
* the RNS end-link controller does not feel the singularity: moving the path's end from 99.52 % to
  99.91 % of the reach changes its peak joint speed by < 10 % (measured +2.8 %; with a1 held, a2–a3
  follow the hand at the reference's speed, 0.118 m/s at most) and keeps its torque within the static
  bound 2 F_ref x 1.10 m = 11 N·m (measured 5.3 N·m);
* OSF does (τ_a = 0: nothing holds its null space): at 99.91 % its peak joint speed is >= 2x the RNS one
  (measured 4.03 vs 1.19 rad/s), its torque >= 4x (44.5 vs 5.3 N·m; joint accelerations 175 vs 3.9 rad/s²),
  and once the hand has stopped its joints keep moving — self-motion >= 10x the RNS one (measured 4.03 vs
  0.005 rad/s; OSF's speed peak is at 3.73 s, in the hold): the arm reconfigures while the hand holds
  still, Fig. 10's "spurious link motion". (At shift 0, 99.52 %, OSF's peaks equal the RNS ones but its
  self-motion is already 0.45 vs 0.002 rad/s.)

The factors asserted are ~half the measured ones: the margin for round-off grown over a 4 s closed loop
near a singularity. Marked slow: four 4 s runs, ~35 s of CPU.
"""

from __future__ import annotations

import numpy as np
import pytest

from rnsqp.sim.loop import simulate
from rnsqp.sims import endlink as S
from rnsqp.sims.endlink_report import metrics as s5_metrics

pytestmark = pytest.mark.slow
TAU_STATIC = 2 * S.F_REF * 1.10  # N·m: the 5 N press at the hand's full reach, doubled for the motion


def arrive(shift: float) -> S.PathSpec:
    """The near-singular semicircle run backward, its cylinder moved out by ``shift`` [m] (the scenario
    endlink-osf-singular-end is shift ARRIVE_SHIFT = 4 mm)."""
    return S.arriving(S.PATHS["near-singular"], shift)


def run(spec: S.PathSpec, controller: str) -> dict:
    system = S.scenario_system(spec)
    ctrl, _ = S.make_controller(system, spec, controller)
    r = simulate(system, ctrl, S.DURATION, state=S.initial_state(system, spec), progress=False,
                 on_tick=S.tick_logger(system, spec, S.hand_path(spec), S.force_ramp()), controller_name=controller)
    m = s5_metrics(r, system, S.T_RAMP + S.T_PATH + 0.1)
    m["nan_ticks"] = r.metrics["nan_ticks"]
    m["joint_acc_peak_rad_s2"] = float(np.max(np.abs(r.log["qacc"][:, list(system.actuated)])))
    m["speed_peak_at_s"] = float(r.t[np.argmax(np.abs(r.log["v"][:, list(system.actuated)]).max(axis=1))])
    return m


@pytest.fixture(scope="module")
def runs():
    out = {(shift, c): run(arrive(shift), c) for shift in (0.0, 0.004) for c in ("qp", "osf")}
    keys = ("reach_max", "jacobian_sigma_min_m", "joint_speed_peak_rad_s", "speed_peak_at_s", "joint_acc_peak_rad_s2",
            "tau_peak_Nm", "joint_speed_after_path_rad_s", "a1_excursion_rad", "path_error_rms_mm", "force_error_rms_N")
    for (shift, c), m in out.items():
        print(f"\narrive+{shift * 1e3:g}mm {c}: " + ", ".join(f"{k} {m[k]:.4g}" for k in keys))
    return out


def test_equal_end_link_performance(runs):
    for key, m in runs.items():
        assert m["nan_ticks"] == 0, key
        assert m["path_error_rms_mm"] <= 1.0 and m["force_error_rms_N"] <= 0.5, (key, m)
    # the path's end is at the stretch: p4 at 99.91 % of its reach (the geometry), measured 99.90 % qp, 99.92 % osf
    assert runs[0.004, "qp"]["reach_max"] > 0.998 and runs[0.004, "osf"]["reach_max"] > 0.998


def test_rns_end_link_does_not_feel_the_singularity(runs):
    near, far = runs[0.004, "qp"], runs[0.0, "qp"]
    assert near["joint_speed_peak_rad_s"] <= 1.1 * far["joint_speed_peak_rad_s"], (near, far)
    assert near["tau_peak_Nm"] <= TAU_STATIC
    assert near["joint_speed_after_path_rad_s"] < 0.05  # the hand stops, so do the joints (measured 0.005)


def test_osf_reconfigures_the_arm_with_joint_speed_peaks(runs):
    qp, osf = runs[0.004, "qp"], runs[0.004, "osf"]
    assert osf["joint_speed_peak_rad_s"] >= 2 * qp["joint_speed_peak_rad_s"], (qp, osf)
    assert osf["tau_peak_Nm"] >= 4 * qp["tau_peak_Nm"], (qp, osf)
    assert osf["joint_speed_after_path_rad_s"] >= 10 * qp["joint_speed_after_path_rad_s"], (qp, osf)
