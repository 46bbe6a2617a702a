"""The independent certificate of Talos's support balance (rnsqp/sim/mujoco_reference_talos.py), in MuJoCo.

Physical facts checked:

* the partition ``support``'s rows (free-flyer angular rows, linear rows eliminated by the Schur complement of
  rnsqp/rns.py) are the centroidal angular momentum's joint columns in base axes: MuJoCo's bodies summed
  (``mj_jacBodyCom``) equal the Schur complement of ``mj_fullM``, and the rate ``dM_bm/dt dθ`` from the bodies'
  ``mj_jacDot`` at the base-at-rest velocity equals a central difference of that Schur complement; Pinocchio's
  coupling (what the QP uses) equals both;
* F_ref of the tick (the feedback's input, read by the reference) is ``-KD_L L_b`` with L_b MuJoCo's own
  angular momentum about the CoM (``mj_subtreeVel``) in base axes;
* in closed loop, on talos-standing and talos-balance, the plan equals the lexicographic cascade soles / coupling
  moment / CoM / hand / posture computed from MuJoCo on every tick where nothing binds; the ticks where a
  gripper's joint limit binds are counted apart (the limit moves the plan by O(1) there) and compared again with
  that joint held beside the soles at its bound, which the reference computes from MuJoCo's data and the rule's
  documented parameters (the cascade is the plan there too, and the bound is the plan's on every such tick: the
  quadratic's root, also below -a_b where the gripper starts too fast for a_b);
* the reference with a 1 % wrong CoM kp, hand kp, posture kp, contact kd or F_ref is told apart.

Tolerances. The reference's own round-off: the cascade's SVDs of levels of <= 32 rows, each level's smallest
singular value (inside the freedom left by the levels above) >= 0.033 of its largest (measured over the runs
below): cond <= 30 a level, ~30 eps ~ 7e-15 relative each; the plan solves the same rows (Pinocchio's
coordinates, no solve with M: the EoM rows are free) with its own round-off of that order. Measured 2.4e-14 ..
2.8e-14. 1e-8 (tests/test_mujoco_reference.py's AGREE) is far above round-off and far below what a modelling
difference (a wrong frame of the free joint, a wrong inertia convention, a missed drift term) or a 1 % wrong
gain shows (measured 1.3e-4 .. 6.4e-3). Static checks (three random states): the two sums of MuJoCo's matrices
agree to round-off (measured 4e-16 .. 7e-16, Pinocchio's M_bm and rate 7e-16 and 8e-16 .. 3e-15; asserted 1e-12);
the central difference (joint motion 1e-5 each side) carries h² truncation ~1e-10 (measured 4e-11 .. 2e-10,
asserted 1e-8).
"""

from __future__ import annotations

import dataclasses
import warnings

import mujoco
import numpy as np
import pytest

from rnsqp.sim.mujoco_reference import METRIC, ReferenceCertificate, full_mass
from rnsqp.sim.mujoco_reference_talos import MujocoSupportBalance, support_certificates
from rnsqp.sims.registry import SCENARIOS

warnings.filterwarnings("ignore", message=".*dropped the URDF joint friction.*")
talos = pytest.importorskip("rnsqp.sims.talos")

AGREE = 1e-8  # relative; see the module doc
B, E, TH = [3, 4, 5], [0, 1, 2], np.arange(6, 38)  # the free joint's angular, linear dofs; the joints


def _schur(M: np.ndarray) -> np.ndarray:
    return M[np.ix_(B, TH)] - M[np.ix_(B, E)] @ np.linalg.solve(M[np.ix_(E, E)], M[np.ix_(E, TH)])


@pytest.fixture(scope="module")
def pushed():
    return talos.build_push("qp", 0.0)


def _states(setup, n: int = 3):
    """MuJoCo data at the settled stance with random joint offsets (±0.2 rad) and velocities (N(0, 0.5))."""
    rng, m = np.random.default_rng(7), setup.system.mj_model
    for _ in range(n):
        d = setup.system.make_mujoco_data(setup.state)
        d.qpos[7:] += rng.uniform(-0.2, 0.2, m.nv - 6)
        d.qvel[:] = rng.normal(0.0, 0.5, m.nv)
        mujoco.mj_forward(m, d)
        yield d


def test_support_rows_are_the_partitions_schur_complement_and_its_rate(pushed):
    law = pushed.certificates[0].law
    m, system = pushed.system.mj_model, pushed.system
    part = system.make_partition("support", base="root_joint[3:6]", eliminate="root_joint[0:3]", active="*")
    from rnsqp.rns import coupling  # the QP's side, for comparison only

    for d in _states(pushed):
        A, rate = law.support_rows(d)
        assert np.all(A[:, :6] == 0.0)
        schur = _schur(full_mass(m, d))
        assert np.max(np.abs(A[:, 6:] - schur)) <= 1e-12 * np.max(np.abs(schur))
        h = 1e-5 / np.max(np.abs(d.qvel))
        side = []
        for step in (h, -h):
            dd = mujoco.MjData(m)
            dd.qpos[:] = d.qpos
            mujoco.mj_integratePos(m, dd.qpos, d.qvel, step)
            mujoco.mj_fwdPosition(m, dd)
            side.append(_schur(full_mass(m, dd)))
        fd = (side[0] - side[1]) / (2 * h) @ d.qvel[TH]
        assert np.max(np.abs(rate - fd)) <= 1e-8 * np.max(np.abs(fd))
        st = system.state_from_mujoco(d)
        c = coupling(system.dynamics(st.q, st.v), part)
        assert np.max(np.abs(c.M_bm - A[:, 6:])) <= 1e-12 * np.max(np.abs(c.M_bm))
        assert np.max(np.abs(c.Mdot_bm @ st.v[TH] - rate)) <= 1e-12 * np.max(np.abs(rate))


class _FrefSpy:
    """On every tick: |F_ref - (-KD_L L_b)| with L_b = R_b^T (MuJoCo's angular momentum about the CoM)."""

    def __init__(self, system, balance):
        self.model, self.balance = system.mj_model, balance
        self.scratch = mujoco.MjData(self.model)

    def reset(self):
        self.worst, self.largest = 0.0, 0.0

    def on_tick(self, t, state, command, data):
        d = self.scratch
        d.qpos[:], d.qvel[:] = data.qpos, data.qvel
        mujoco.mj_fwdPosition(self.model, d)
        mujoco.mj_comVel(self.model, d)
        mujoco.mj_subtreeVel(self.model, d)
        L_b = data.xmat[1].reshape(3, 3).T @ d.subtree_angmom[1]  # body 1: the base, its subtree the robot
        F = -talos.KD_L * L_b
        self.worst = max(self.worst, float(np.linalg.norm(self.balance.F - F)))
        self.largest = max(self.largest, float(np.linalg.norm(F)))

    def metrics(self):
        return {}


@pytest.mark.parametrize("name", ["talos-standing", "talos-balance"])
def test_talos_plan_equals_the_mujoco_support_balance(name):
    """1 s of each (talos-balance: the push ramps in from 0.3 s): the plan is the MuJoCo cascade on every tick
    where nothing binds (measured 2.8e-14 standing, 2.7e-14 balance over 415 / 416 of the 1,000 ticks; on the
    quick run's 2 s of talos-balance 2.4e-14 over 1,416 ticks); where a gripper joint's upper limit binds (585 / 584
    ticks, all in the first 0.6 s as the stance settles) the plan departs by O(1) (measured 0.39-0.40): the
    certificate sees the limit. F_ref is the damping of MuJoCo's own centroidal angular momentum (measured 9e-15 of
    its largest value, 4-6 N m; asserted 1e-10: Pinocchio's Schur complement and MuJoCo's subtree momentum differ
    by round-off only)."""
    setup = SCENARIOS[name].build("qp")
    spy = _FrefSpy(setup.system, setup.context.parts.balance)
    setup.certificates = [*setup.certificates, spy]
    run = setup.simulate("qp", 1.0)
    m = {**run.metrics, **setup.certificates[0].metrics()}
    assert m[f"{METRIC}_ticks"] + m[f"{METRIC}_binding_ticks"] == m["ticks"] == 1000
    assert m[f"{METRIC}_ticks"] > 300 and m[f"{METRIC}_binding_ticks"] > 0
    assert m["mujoco_closed_form_ddq_norm_max"] > 1.0  # the stance settles: not a comparison of zeros
    assert m[f"{METRIC}_max"] <= AGREE
    assert m[f"{METRIC}_binding_max"] > 1e-2
    # where the gripper's limit binds, the plan is the cascade with that joint held at its bound together with the
    # soles, the bound computed by the reference (MuJoCo's jnt_range, qpos, qvel; the rule's documented parameters,
    # a_brake from MuJoCo's motor and home inertia): measured 2.9e-14 relative over the ticks where the bounds
    # agree: all of them (585 on talos-standing), to 2.1e-14 rad/s², the gripper starting too fast for a_b = 10 rad/s²
    # on the first 419 (the parabola's root below -a_b, up to 29.4 rad/s²: one horizon of harder braking)
    assert m[f"{METRIC}_held_ticks"] == m[f"{METRIC}_binding_ticks"]
    rules = setup.certificates[0].bound_summary()
    assert rules["parabola"]["ticks"] > 100 and all(r["off"] == 0 for r in rules.values()), rules
    assert m[f"{METRIC}_bound_off_ticks"] == 0
    assert m[f"{METRIC}_held_max"] <= AGREE
    assert spy.largest > 0.0 and spy.worst <= 1e-10 * spy.largest


def _variant(setup, **change) -> ReferenceCertificate:
    """The setup's reference with some of its parameters changed (a second certificate on the same run)."""
    cert = support_certificates(setup.controller, setup.context.parts.balance)[0]
    law = cert.law
    for level in ("com", "hand", "posture"):
        if level in change:
            setattr(law, level, dataclasses.replace(getattr(law, level), **change[level]))
    if "contact_kd" in change:
        law.soles = [(body, change["contact_kd"]) for body, _ in law.soles]
    if "F_scale" in change:
        imposed = law.imposed
        law.imposed = lambda t: change["F_scale"] * np.asarray(imposed(t))
    return cert


def test_talos_reference_tells_a_wrong_gain_apart():
    """Not vacuous: 1 % off in the CoM kp, the hand kp, the posture kp, the soles' kd or F_ref shows far beyond the
    tolerance over 1 s of talos-balance (measured 7.5e-4, 5.4e-3, 2.0e-3, 6.7e-4, 2.4e-4; over 1 s of
    talos-standing 1.3e-4, 5.5e-3, 2.0e-3, 6.7e-4, 2.5e-4; over 2 s of talos-balance 6.3e-4, 6.4e-3, 3.0e-3, 5.7e-4,
    3.2e-4)."""
    setup = talos.build_push("qp", talos.NOMINAL_PUSH_N)
    good = setup.certificates[0]
    bad = {"com kp": _variant(setup, com=dict(kp=1.01 * talos.COM_KP)),
           "hand kp": _variant(setup, hand=dict(kp=1.01 * talos.HAND_KP)),
           "posture kp": _variant(setup, posture=dict(kp=1.01 * talos.POSTURE_KP)),
           "contact kd": _variant(setup, contact_kd=1.01 * talos.CONTACT_KD),
           "F_ref": _variant(setup, F_scale=1.01)}
    setup.certificates = [good, *bad.values()]
    setup.simulate("qp", 1.0)
    assert good.metrics()[f"{METRIC}_max"] <= AGREE
    gaps = {k: c.metrics()[f"{METRIC}_max"] for k, c in bad.items()}
    assert min(gaps.values()) > 1e3 * AGREE, gaps


def test_support_reference_refuses_what_it_does_not_cover(pushed):
    law = pushed.certificates[0].law
    system = pushed.system
    other = system.make_partition("whole", base="root_joint", active="*")
    with pytest.raises(ValueError, match="centroidal rows"):
        MujocoSupportBalance(system, [("left_sole_link", 1.0)], other, law.imposed, law.com, law.hand, law.posture)
    with pytest.raises(KeyError):
        MujocoSupportBalance(system, [("no_such_sole", 1.0)], system.make_partition(
            "support", base="root_joint[3:6]", eliminate="root_joint[0:3]", active="*"), law.imposed, law.com,
            law.hand, law.posture)
    assert talos.build_push("none", 0.0).certificates == []  # the stiff posture has no support moment to certify
