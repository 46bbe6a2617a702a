"""Controller hooks: what runs after each tick's solve, before the motor limits (see rnsqp.controller).

A hook is any object with ``after_step(state, cmd)`` (it may change ``cmd.tau``) and/or ``reset()``.
"""

from __future__ import annotations

import numpy as np

from .system import State, System


class JointImpedance:
    """Joint impedance added to the planned torques: ``tau += K (q_ref - q) - D dq`` on the actuated joints.

    Args:
        system: the robot.
        stiffness: K [N·m/rad] (scalar or one per actuator, actuator order).
        damping: D [N·m·s/rad] (scalar or one per actuator).
        q_ref: joint positions [rad] in actuator order (default: the home keyframe's).

    The sum is then held to the motor limits by the Controller (and any clipping is reported).
    """

    def __init__(self, system: System, stiffness: float | np.ndarray, damping: float | np.ndarray,
                 q_ref: np.ndarray | None = None):
        nu = system.nu
        self.system = system
        self.K = _per_actuator(stiffness, nu, "stiffness")
        self.D = _per_actuator(damping, nu, "damping")
        home = system.joint_positions(system.keyframe().q)[system.actuated]
        self.q_ref = home if q_ref is None else np.asarray(q_ref, dtype=float)
        if self.q_ref.shape != (nu,):
            raise ValueError(f"JointImpedance: q_ref has shape {self.q_ref.shape}; expected ({nu},) in actuator order")

    def after_step(self, state: State, cmd) -> None:
        s = self.system
        q = s.joint_positions(state.q)[s.actuated]
        cmd.tau = cmd.tau + self.K * (self.q_ref - q) - self.D * state.v[s.actuated]


def _per_actuator(x, nu: int, what: str) -> np.ndarray | float:
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        if not np.isfinite(a) or a < 0:
            raise ValueError(f"JointImpedance: {what} must be finite and >= 0, got {x!r}")
        return float(a)
    if a.shape != (nu,) or not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ValueError(f"JointImpedance: {what} must be a scalar or {nu} finite values >= 0 (actuator order), got shape {a.shape}")
    return a
