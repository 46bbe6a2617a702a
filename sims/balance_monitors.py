"""Measuring the S6 balance scenarios in MuJoCo (sims/balance.py, sims/talos.py): what both share.

The monitors (``on_tick``) of the planar models (:class:`BoxSoleMonitor`) and of Talos (:class:`MeshFootMonitor`),
built on the runner's probes (:mod:`rnsqp.sim.probes`: sole loads, windowed CoP, support margins); the push
trials they decide are :class:`rnsqp.sim.bisection.PushTrials`, the push :class:`rnsqp.sim.disturbance.SitePush`.
Definitions: docs/systems/S6-balance.md.
"""

from __future__ import annotations

import math

import numpy as np

from rnsqp.laws.balance import Fell
from rnsqp.sim.disturbance import SitePush
from rnsqp.sim.probes import (CopWindow, box_corners, centre_of_pressure, hull, normal_loads, polygon_margin,
                              rectangle_margin)
from rnsqp.system import System


class BoxSoleMonitor:
    """on_tick of the planar models: MuJoCo's CoP, foot tilt (the FallGuard's joint) and support margin (the
    bounding rectangle of the box soles carrying >= ``contact_min_n``); feeds the lift-leg switching rule.
    ``parts``: .ctrl, .guard, .balance, .switch (sims/balance.py). Running extremes are kept for every tick."""

    def __init__(self, system: System, plant, push: SitePush, parts, contact_min_n: float, cop_filter_s: float):
        self.system, self.plant, self.push, self.parts, self.contact_min_n = system, plant, push, parts, contact_min_n
        m = system.mj_model
        self.geoms = [m.geom(s.geom).id for s in plant.soles]
        self.geom_sole = {g: k for k, g in enumerate(self.geoms)}
        self.floor = m.geom("floor").id
        self.sites = [m.site(s.site).id for s in plant.soles]
        self.tilt_max = 0.0
        self.margin_min = self.margin_min_raw = math.inf
        self.cop_window = CopWindow(cop_filter_s, m.opt.timestep)
        self.lost_contact = False

    def support_corners(self, data, fn: np.ndarray) -> np.ndarray:
        """The corners (world, m) of the box soles carrying >= ``contact_min_n`` (normal loads ``fn`` [N])."""
        return np.array([c for k, g in enumerate(self.geoms) if fn[k] >= self.contact_min_n
                         for c in box_corners(self.system.mj_model, data, g)])

    @staticmethod
    def support_margin(corners: np.ndarray, cop: np.ndarray) -> float:
        """Distance [m] of the CoP to the edge of the bounding rectangle of ``corners`` (>0 inside; NaN: none)."""
        if not len(corners) or not np.all(np.isfinite(cop)):
            return math.nan
        return rectangle_margin(corners, cop)

    def __call__(self, t, state, command, data) -> dict:
        self.push.bind(data)
        fn, moment = normal_loads(self.system.mj_model, data, self.floor, self.geom_sole, len(self.geoms))
        cop = centre_of_pressure(moment, fn.sum())
        corners = self.support_corners(data, fn)
        raw = self.support_margin(corners, cop)
        cop_f = self.cop_window.add(moment, float(fn.sum()))
        margin = self.support_margin(corners, cop_f)
        tilt = self.parts.guard.tilt_deg(state.q)
        self.tilt_max = max(self.tilt_max, tilt)
        if fn[0] < self.contact_min_n:
            self.lost_contact = True
        self.margin_min = min(self.margin_min, margin if math.isfinite(margin) else 0.0)
        self.margin_min_raw = min(self.margin_min_raw, raw if math.isfinite(raw) else 0.0)
        centre, axis = data.site_xpos[self.sites[0]], self.plant.axis
        out = {"push_N": float(self.push.push.magnitude * self.push.push.level(t)), "foot_tilt_deg": tilt,
               "cop_axis_m": float(cop_f[axis] - centre[axis]), "cop_margin_m": margin,
               "cop_axis_raw_m": float(cop[axis] - centre[axis]), "sole_force_N": fn.copy()}
        b = self.parts.balance
        if b is not None and b._t is not None:
            out.update(mu_hat_Nm=b.mu, F_ref_Nm=float(b.F[0]), com_u_m=b.u, com_u_ref_m=b.u_ref,
                       coupling_momentum=b.L, F_clipped=float(b.clipped))
        if self.plant.liftleg:
            out["single_support"] = float(self.parts.ctrl.phase == "single")
            if self.parts.switch is not None:
                self.parts.switch.observe(self.parts.ctrl, t, fn[1])
        return out


class MeshFootMonitor:
    """on_tick of Talos: MuJoCo's sole loads (the foot bodies' meshes), CoP, support margin (the convex hull of the
    sole rectangles carrying >= ``contact_min_n``) and sole tilts (angle of the sole body's z axis to the
    vertical); the fall rule: beyond ``give_up_deg`` ``parts.ctrl.halt()``, with ``abort`` :class:`Fell` beyond
    ``tilt_limit_deg`` or a lost sole. Counts the ticks with a relaxed level."""

    def __init__(self, system: System, parts, feet, soles, length: float, width: float, *, contact_min_n: float,
                 cop_filter_s: float, give_up_deg: float, tilt_limit_deg: float, abort: bool = False):
        self.system, self.parts, self.abort = system, parts, abort
        self.contact_min_n, self.give_up, self.tilt_limit = contact_min_n, give_up_deg, tilt_limit_deg
        m = system.mj_model
        self.floor = m.geom("floor").id
        bodies = [m.body(f).id for f in feet]
        self.geom_foot = {g: k for g in range(m.ngeom) for k, b in enumerate(bodies) if m.geom_bodyid[g] == b}
        self.soles = [m.body(s).id for s in soles]
        self.corners = np.array([[sx * 0.5 * length, sy * 0.5 * width, 0.0] for sx in (-1, 1) for sy in (-1, 1)])
        self.cop_window = CopWindow(cop_filter_s, m.opt.timestep)
        self.tilt_max = 0.0
        self.margin_min = math.inf
        self.lost_contact = False
        self.com0: np.ndarray | None = None
        self.com_drift_max = 0.0
        self.relaxed_ticks = 0

    def __call__(self, t, state, command, data) -> dict:
        if any(lv.status == "relaxed" for lv in command.levels):
            self.relaxed_ticks += 1
        fn, moment = normal_loads(self.system.mj_model, data, self.floor, self.geom_foot, len(self.soles))
        cop = self.cop_window.add(moment, float(fn.sum()))
        tilt = max(math.degrees(math.acos(min(1.0, float(data.xmat[b][8])))) for b in self.soles)  # R_zz
        self.tilt_max = max(self.tilt_max, tilt)
        if np.any(fn < self.contact_min_n):
            self.lost_contact = True
        corners = [data.xpos[b][:2] + (data.xmat[b].reshape(3, 3) @ self.corners.T).T[:, :2]
                   for k, b in enumerate(self.soles) if fn[k] >= self.contact_min_n]
        margin = polygon_margin(hull(np.vstack(corners)), cop[:2]) if corners and np.all(np.isfinite(cop)) else 0.0
        self.margin_min = min(self.margin_min, margin)
        com = data.subtree_com[0].copy()
        if self.com0 is None:
            self.com0 = com
        self.com_drift_max = max(self.com_drift_max, float(np.linalg.norm(com[:2] - self.com0[:2])))
        if tilt > self.give_up:
            self.parts.ctrl.halt()  # from the next tick: zero torque, no solve
        if self.abort and (tilt > self.tilt_limit or self.lost_contact):
            raise Fell
        out = {"sole_tilt_deg": tilt, "sole_force_N": fn, "cop_x_m": float(cop[0]), "cop_y_m": float(cop[1]),
               "cop_margin_m": margin, "com_mujoco_m": com}
        b = self.parts.balance
        if b is not None and b._t is not None:
            out.update(mu_hat_Nm=b.mu.copy(), lean_m=b.lean.copy(), L_G=b.L.copy(), F_ref_Nm=b.F.copy())
        return out

