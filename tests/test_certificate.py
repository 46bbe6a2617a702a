"""The certificate from MuJoCo's own physics: the q̈ the controller planned is the q̈ MuJoCo computes under the
torques it sent (MuJoCo's mass matrix, bias, springs, dampers and limit forces via mj_forward; Pinocchio's
model is not used on that side), on every logged tick, including ticks where a joint limit binds.

Tolerance 1e-9 relative to the run's largest |q̈|: both sides are round-off apart (measured 1e-13 to 5e-12);
a modelling difference (a damper, an armature, a gear or a frame convention missed) shows at 1e-3 or more.
"""

from __future__ import annotations

from rnsqp.sims.registry import SCENARIOS


def test_mujoco_realises_the_plan_also_on_ticks_where_a_joint_limit_binds():
    m = SCENARIOS["space-attitude"].run(controller="qp", duration=4.0, out=None, progress=False).metrics
    assert any(k.startswith("joint_limit:") for k in m["binding_ticks"]), m["binding_ticks"]  # measured: 968 ticks
    assert m["plan_vs_mujoco_max"] < 1e-9


def test_mujoco_realises_the_plan_on_an_elastic_base():
    # springs and dampers on the base: MuJoCo's passive forces against the System's (Pinocchio drops them)
    m = SCENARIOS["flexible-base"].run(controller="qp", duration=1.0, out=None, progress=False).metrics
    assert m["plan_vs_mujoco_max"] < 1e-9


def test_the_certificate_sees_forces_the_plan_did_not_have():
    # the closed-form law ignores the joint limits: MuJoCo's limit force then acts, and the gap is O(1)
    m = SCENARIOS["space-attitude"].run(controller="closed-form", duration=4.0, out=None, progress=False).metrics
    assert m["plan_vs_mujoco_max"] > 0.1  # measured 0.98


def test_ticks_whose_torques_a_hook_changed_are_not_counted_against_the_plan():
    # a joint impedance hook adds torques after the solve: MuJoCo then accelerates by the sum, not by the plan;
    # those ticks are left out of the certificate instead of read as a model error
    import warnings

    import numpy as np

    import rnsqp
    from rnsqp.tasks import Posture

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        panda = rnsqp.load("panda")
    panda.mj_model.opt.timestep = 1e-3  # the URDF import's default is 2 ms; the judge runs at 1 kHz or faster
    plain = rnsqp.simulate(panda, rnsqp.Controller(panda, Posture(kp=50.0, kd=14.0)), 0.05, progress=False).metrics
    hooked = rnsqp.simulate(panda, rnsqp.Controller(panda, Posture(kp=50.0, kd=14.0),
                                                     hooks=[rnsqp.JointImpedance(panda, 0.0, 5.0)]), 0.05,
                            progress=False).metrics
    assert plain["plan_vs_mujoco_max"] < 1e-9 and plain["plan_sent_ticks"] == plain["ticks"]
    # only the first tick (at rest: the damping adds nothing) sent the plan's own torques
    assert hooked["plan_sent_ticks"] <= 1 < hooked["ticks"]
    assert hooked["plan_vs_mujoco_max"] is None or hooked["plan_vs_mujoco_max"] < 1e-9
    assert np.isfinite(plain["plan_vs_mujoco_abs_max"])
