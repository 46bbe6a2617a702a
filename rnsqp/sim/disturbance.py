"""External wrenches on bodies during a run: :class:`Disturbance` (what), :class:`Disturber` (writes MjData),
:class:`SitePush` (a push at a site that moves with its body).

A disturbance sees the physics only through ``data.xfrc_applied`` (a wrench per body at its centre of mass,
world axes: MuJoCo's convention), re-evaluated by the loop before every physics step. Subclasses may read
the live ``MjData`` themselves (:class:`SitePush`).
Units: N, N·m, s (simulation time), m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Iterable

import mujoco
import numpy as np

from ..system import System
from ..trajectory import ForcePulse

__all__ = ["Disturbance", "Disturber", "SitePush", "turned_about_vertical"]


@dataclass
class Disturbance:
    """An external wrench on a body, in world axes, active during ``[t0, t1)`` (simulation time, s).

    ``force`` [N] and ``torque`` [N·m] are 3-vectors, or ``force`` is a callable ``t -> (force, torque)``
    evaluated at the absolute simulation time (``torque`` is then ignored). Without ``point`` the force
    acts at the body's centre of mass (MuJoCo's ``xfrc_applied`` convention). With ``point`` (a
    world-axes offset of the application point from the body's origin, m) the disturber adds the moment
    ``r x f`` with ``r = x_body + point - x_com``, so the wrench is that of the force applied at that point.
    """

    body: str
    force: np.ndarray | Callable[[float], tuple[np.ndarray, np.ndarray]]
    torque: np.ndarray = field(default_factory=lambda: np.zeros(3))
    t0: float = 0.0
    t1: float = math.inf
    point: np.ndarray | None = None

    def active(self, t: float) -> bool:
        return self.t0 <= t < self.t1

    def wrench(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(force, torque) at time t, world axes (zero outside ``[t0, t1)``), before the point moment."""
        if not self.active(t):
            return np.zeros(3), np.zeros(3)
        if callable(self.force):
            f, m = self.force(t)
        else:
            f, m = self.force, self.torque
        f = np.asarray(f, dtype=float).reshape(3)
        m = np.zeros(3) if m is None else np.asarray(m, dtype=float).reshape(3)
        return f, m


class Disturber:
    """Writes the active disturbances into ``data.xfrc_applied`` (only the rows of their bodies)."""

    def __init__(self, system: System, disturbances: Iterable[Disturbance]):
        self.items: list[tuple[int, Disturbance]] = []
        m = system.mj_model
        for d in disturbances:
            bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, d.body)
            if bid < 0:
                bodies = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(1, m.nbody)]
                raise KeyError(f"disturbance on body {d.body!r}: robot {system.name!r} has no such body "
                               f"(bodies: {', '.join(b for b in bodies if b)})")
            if d.point is not None and np.shape(d.point) != (3,):
                raise ValueError(f"disturbance on body {d.body!r}: point must be a 3-vector, got shape {np.shape(d.point)}")
            if not callable(d.force) and np.shape(d.force) != (3,):
                raise ValueError(f"disturbance on body {d.body!r}: force must be a 3-vector or a callable")
            self.items.append((bid, d))
        self.bodies = sorted({bid for bid, _ in self.items})
        self.needs_kinematics = any(d.point is not None for _, d in self.items)
        self.names = {bid: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, bid) for bid in self.bodies}

    def apply(self, model: mujoco.MjModel, data: mujoco.MjData, t: float) -> dict[int, np.ndarray]:
        """Set the xfrc rows of the disturbed bodies for time t; returns body id -> wrench [f; m] at the CoM."""
        if not self.items:
            return {}
        if self.needs_kinematics and any(d.point is not None and d.active(t) for _, d in self.items):
            mujoco.mj_kinematics(model, data)  # xpos/xipos at the current qpos (mj_step leaves them one step old)
        out = {bid: np.zeros(6) for bid in self.bodies}
        for bid, d in self.items:
            f, m = d.wrench(t)
            if d.point is not None and d.active(t):
                r = data.xpos[bid] + np.asarray(d.point, dtype=float) - data.xipos[bid]
                m = m + np.cross(r, f)
            out[bid][:3] += f
            out[bid][3:] += m
        for bid, w in out.items():
            data.xfrc_applied[bid] = w
        return out


class SitePush(Disturbance):
    """A :class:`~rnsqp.trajectory.ForcePulse` applied at a site of a body: the moment about the body's CoM is
    ``(site - com) x f`` with the site where it is now, so it follows the body's rotation.

    ``point`` is a fixed world offset; here the offset is read from the MjData that :meth:`bind` receives
    (bind it before the push starts, e.g. from ``on_tick``; unbound, the force acts at the CoM).
    """

    def __init__(self, system: System, body: str, site: str, push: ForcePulse):
        super().__init__(body=body, force=np.zeros(3), t0=push.t0, t1=push.t1)
        m = system.mj_model
        self.push = push
        self.bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
        self.sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site)
        if self.sid < 0:
            raise KeyError(f"robot {system.name!r} has no site {site!r}")
        self.data: mujoco.MjData | None = None

    def bind(self, data: mujoco.MjData) -> None:
        """The MjData whose site and CoM positions the moment uses."""
        self.data = data

    def wrench(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        f = self.push.force(t)
        if self.data is None or not np.any(f):
            return f, np.zeros(3)
        r = self.data.site_xpos[self.sid] - self.data.xipos[self.bid]  # site minus the body's CoM
        return f, np.cross(r, f)


def turned_about_vertical(direction, heading_deg: float) -> tuple[float, float, float]:
    """``direction`` (world axes) turned by ``heading_deg`` [deg] about the world z axis (positive: x towards y)."""
    h = math.radians(heading_deg)
    x, y, z = (float(c) for c in direction)
    return (x * math.cos(h) - y * math.sin(h), x * math.sin(h) + y * math.cos(h), z)
