"""The closed loop linearised about a state: a controller tick and MuJoCo's physics, by finite differences.

The loop of :mod:`rnsqp.sim.loop` maps MuJoCo's state ``x = (qpos, qvel)`` at one tick to the next:
``ctrl = controller(x)`` held (zero-order hold) over the tick's physics steps. :func:`closed_loop_jacobian`
differentiates that map (central differences, one tick per evaluation), or, with ``continuous=True``, the
continuous-time field ``dx/dt = (qvel, qacc(x, ctrl(x)))`` (no hold, no integrator: what the loop would be
at an infinite rate). :func:`continuous_poles` turns either into poles [1/s]. Robots without free joints
only (qpos and qvel then have the same size, so the state's finite differences are plain).
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..system import State, System

__all__ = ["closed_loop_jacobian", "continuous_poles"]


def closed_loop_jacobian(system: System, controller, state: State, continuous: bool = False, rate_hz: float = 1000.0,
                         eps: float = 1e-6) -> np.ndarray:
    """d x_next / d x (or d (dx/dt) / d x) of the closed loop at ``state``, in MuJoCo's (qpos, qvel).

    ``controller``: anything with ``step(state) -> command.tau`` (actuator order, N·m), stateless between
    ticks for the derivative to mean anything (it is reset before and after). ``eps``: the perturbation
    [rad, m, rad/s, m/s].
    """
    m = system.mj_model
    if m.nq != m.nv:
        raise ValueError(f"robot {system.name!r}: closed_loop_jacobian needs qpos and qvel of equal size (no free or ball joint)")
    n_steps = int(round(1.0 / (rate_hz * m.opt.timestep)))
    if n_steps < 1 or abs(n_steps * m.opt.timestep * rate_hz - 1.0) > 1e-9:
        raise ValueError(f"robot {system.name!r}: rate {rate_hz} Hz is not a whole number of {m.opt.timestep} s steps")
    d = mujoco.MjData(m)
    x0 = np.concatenate([system.bridge.qpos_from_q(state.q), system.bridge.qvel_from_v(state.q, state.v)])

    def f(x):
        d.qpos[:], d.qvel[:], d.time = x[: m.nq], x[m.nq :], 0.0
        mujoco.mj_forward(m, d)
        d.ctrl[:] = system.torque_to_ctrl(controller.step(system.state_from_mujoco(d)).tau)
        if continuous:
            mujoco.mj_forward(m, d)
            return np.concatenate([d.qvel, d.qacc])
        for _ in range(n_steps):
            mujoco.mj_step(m, d)
        return np.concatenate([d.qpos, d.qvel])

    if hasattr(controller, "reset"):
        controller.reset()
    J = np.zeros((x0.size, x0.size))
    for j in range(x0.size):
        e = np.zeros(x0.size)
        e[j] = eps
        J[:, j] = (f(x0 + e) - f(x0 - e)) / (2.0 * eps)
    if hasattr(controller, "reset"):
        controller.reset()
    return J


def continuous_poles(J: np.ndarray, period_s: float | None = None) -> np.ndarray:
    """Poles [1/s] with positive imaginary part, ascending |s|: ``log(z) / period`` of a one-tick map's
    eigenvalues z, or the eigenvalues themselves for a continuous-time Jacobian (``period_s`` None)."""
    z = np.linalg.eigvals(J).astype(complex)
    lam = z if period_s is None else np.log(z) / period_s
    lam = lam[lam.imag > 1e-9]
    return lam[np.argsort(np.abs(lam))]
