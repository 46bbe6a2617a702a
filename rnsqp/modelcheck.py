"""Independent check that Pinocchio (control model) and MuJoCo (physics) describe the same robot.

At random states: mass matrix, bias forces (Coriolis, centrifugal, gravity, springs, dampers) and
the Jacobian of every site and every body (at the body frame's origin), compared after the coordinate change of :mod:`rnsqp.bridge`.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from .system import System

TOLERANCE = 1e-9


@dataclass
class ModelCheck:
    """Largest relative disagreements (max-abs difference over max-abs value) over the states."""

    name: str
    mass_matrix_err: float
    bias_err: float
    jacobian_err: float

    @property
    def worst(self) -> float:
        return max(self.mass_matrix_err, self.bias_err, self.jacobian_err)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-12))


def check_model(system: System, states: int = 50, seed: int = 0) -> ModelCheck:
    """Compare Pinocchio and MuJoCo at ``states`` random states."""
    rng = np.random.default_rng(seed)
    m = system.mj_model
    d = mujoco.MjData(m)
    sites = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, i) for i in range(m.nsite)]
    # bodies Pinocchio also names as a body frame (a site of the same name would win in frame_id)
    bodies = [(i, n) for i in range(1, m.nbody) if (n := mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, i))
              and n not in sites and system.model.existFrame(n, pin.FrameType.BODY)]
    errs = np.zeros(3)
    M_mj = np.zeros((m.nv, m.nv))
    for _ in range(states):
        st = system.random_state(rng)
        system.state_to_mujoco(st, d)
        mujoco.mj_forward(m, d)
        dyn = system.dynamics(st.q, st.v)
        T = system.bridge.velocity_map(st.q)
        mujoco.mj_fullM(m, M_mj, d.qM) if hasattr(d, "qM") else mujoco.mj_fullM(m, d, M_mj)
        errs[0] = max(errs[0], _rel(T.T @ dyn.M @ T, M_mj))
        # MuJoCo's qacc-level bias differs by M dT/dt v on the free-joint rows (see bridge)
        h_mj = T.T @ (dyn.h + dyn.M @ system.bridge.velocity_map_drift(st.v))
        errs[1] = max(errs[1], _rel(h_mj, d.qfrc_bias - d.qfrc_passive))
        for i, s in enumerate(sites):
            jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
            mujoco.mj_jacSite(m, d, jp, jr, i)
            errs[2] = max(errs[2], _rel(dyn.frame_jacobian(s) @ T, np.vstack([jp, jr])))
        for i, b in bodies:
            jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
            mujoco.mj_jacBody(m, d, jp, jr, i)
            errs[2] = max(errs[2], _rel(dyn.frame_jacobian(b) @ T, np.vstack([jp, jr])))
    return ModelCheck(system.name, *errs)
