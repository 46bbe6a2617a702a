"""MuJoCo measurements: what the physics applied, read from ``MjData`` (the judge's side of a run).

Contact forces (:func:`contacts_world`, :func:`contact_force_world`, :func:`normal_loads`,
:func:`centre_of_pressure`): from ``mj_contactForce``, whose force is the one on ``geom2`` in the contact
frame (rows of ``contact.frame``: the normal from geom1 to geom2, then two tangents); rotated here to world
axes [N], at the contact point ``contact.pos`` [m, world].

Support polygons (:class:`CopWindow`, :func:`box_corners`, :func:`rectangle_margin`, :func:`hull`,
:func:`polygon_margin`): the CoP of contact forces summed over a window of ticks, and its distance to the
edge of the support (> 0 inside) [m, world x-y]. What a foot can stand on, from the model
(:func:`flat_sole_rectangle`, :func:`contact_friction`): the rectangle a planar contact model may use on a
mesh foot, and the friction MuJoCo applies between a surface and the feet.

Unplanned constraint forces (:class:`ConstraintProbe`): after every physics step the loop asks which of
MuJoCo's constraint rows carry force (``data.efc_force != 0``):

* a row of type ``mjCNSTR_LIMIT_JOINT`` is a joint-limit force. The controller never plans one (its
  joint-limit rows keep the joints inside the range, where MuJoCo's limit is inactive), so every such
  row is unplanned; it names the joint;
* a contact row (frictionless, pyramidal or elliptic) is unplanned unless one of the two bodies in
  contact carries a contact the controller planned (a frame of ``controller.contact_frames``: a site's
  or a body's frame; the body it is attached to counts, and so does every body welded to that one —
  e.g. Talos's ``left_sole_link``, a fixed child of the ankle link whose mesh touches the floor). It names
  the two bodies.

Both feed the loop's per-tick log (``unplanned_limit``, ``unplanned_contact``) and metrics
(``unplanned_limit_ticks``, ``unplanned_contact_ticks``, and the names with their tick counts).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Collection, Mapping, Sequence

import mujoco
import numpy as np

__all__ = ["ConstraintProbe", "CopWindow", "box_corners", "centre_of_pressure", "contact_force_world", "contacts_world",
           "contact_friction", "flat_sole_rectangle", "frame_body", "hull", "normal_loads", "polygon_margin",
           "rectangle_margin", "rigid_group"]

_CONTACT_TYPES = (mujoco.mjtConstraint.mjCNSTR_CONTACT_FRICTIONLESS, mujoco.mjtConstraint.mjCNSTR_CONTACT_PYRAMIDAL,
                  mujoco.mjtConstraint.mjCNSTR_CONTACT_ELLIPTIC)


def frame_body(model: mujoco.MjModel, frame: str) -> int:
    """MuJoCo body id carrying a frame name (a site, else a body, else a geom); -1 if none."""
    for obj, owner in ((mujoco.mjtObj.mjOBJ_SITE, model.site_bodyid), (mujoco.mjtObj.mjOBJ_BODY, None),
                       (mujoco.mjtObj.mjOBJ_GEOM, model.geom_bodyid)):
        i = mujoco.mj_name2id(model, obj, frame)
        if i >= 0:
            return int(i if owner is None else owner[i])
    return -1


def rigid_group(model: mujoco.MjModel, body: int) -> list[int]:
    """The bodies welded to ``body`` (no joint between them): up to the first ancestor with a joint, and
    that ancestor's jointless descendants."""
    root = body
    while model.body_jntnum[root] == 0 and model.body_parentid[root] != root and model.body_parentid[root] != 0:
        root = int(model.body_parentid[root])
    group, todo = [root], [root]
    while todo:
        b = todo.pop()
        for c in np.flatnonzero(model.body_parentid == b):
            if c != b and model.body_jntnum[c] == 0:
                group.append(int(c))
                todo.append(int(c))
    return group


class ConstraintProbe:
    """Per physics step: the joint-limit forces and unplanned contacts MuJoCo applied (see module doc)."""

    def __init__(self, model: mujoco.MjModel, planned_frames=()):
        self.model = model
        self.planned = np.zeros(model.nbody, dtype=bool)
        self.set_planned(planned_frames)
        self._contact_types = np.array([int(t) for t in _CONTACT_TYPES])

    def set_planned(self, frames) -> None:
        """Replace the planned contact frames (a controller that switches contacts between phases)."""
        self.planned[:] = False
        for f in frames:
            b = frame_body(self.model, f)
            if b >= 0:
                self.planned[rigid_group(self.model, b)] = True

    def __call__(self, data: mujoco.MjData) -> tuple[list[str], list[str]]:
        """(joints with a limit force, 'body1|body2' of unplanned contacts with force) after a step."""
        n = data.nefc
        if n == 0:
            return [], []
        typ, force, ids = data.efc_type[:n], data.efc_force[:n], data.efc_id[:n]
        acting = force != 0.0
        m = self.model
        limits = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(j)) or f"joint{int(j)}"
                  for j in np.unique(ids[acting & (typ == int(mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT))])]
        contacts = []
        for c in np.unique(ids[acting & np.isin(typ, self._contact_types)]):
            g1, g2 = data.contact.geom1[c], data.contact.geom2[c]
            b1, b2 = m.geom_bodyid[g1], m.geom_bodyid[g2]
            if not (self.planned[b1] or self.planned[b2]):
                contacts.append(f"{mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b1) or b1}|"
                                f"{mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b2) or b2}")
        return limits, contacts


# ---- contact forces ----------------------------------------------------------------------------------
def contacts_world(model: mujoco.MjModel, data: mujoco.MjData, geoms: int | Collection[int],
                   other: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(points (k, 3) [m, world], forces (k, 3) [N, world axes]) of the k contacts between a geom of ``geoms``
    and the geom ``other`` (any geom when None), in MuJoCo's contact order; each force is the one on the
    ``geoms`` side."""
    mine = {geoms} if isinstance(geoms, (int, np.integer)) else set(geoms)
    f6 = np.zeros(6)
    pts, fs = [], []
    for i in range(data.ncon):
        c = data.contact[i]
        if c.geom2 in mine and (other is None or c.geom1 == other):
            sign = 1.0  # mj_contactForce: the force on geom2, along +normal (geom1 -> geom2)
        elif c.geom1 in mine and (other is None or c.geom2 == other):
            sign = -1.0
        else:
            continue
        mujoco.mj_contactForce(model, data, i, f6)
        fs.append(sign * (c.frame.reshape(3, 3).T @ f6[:3]))
        pts.append(c.pos.copy())
    return np.array(pts).reshape(-1, 3), np.array(fs).reshape(-1, 3)


def contact_force_world(model: mujoco.MjModel, data: mujoco.MjData, geoms: int | Collection[int],
                        other: int | None = None) -> np.ndarray:
    """Net contact force [N, world axes] on ``geoms`` (from ``other``, or from every geom when None)."""
    total = np.zeros(3)
    for f in contacts_world(model, data, geoms, other)[1]:
        total += f
    return total


def normal_loads(model: mujoco.MjModel, data: mujoco.MjData, surface: int, group_of: Mapping[int, int],
                 groups: int) -> tuple[np.ndarray, np.ndarray]:
    """Normal contact forces between the geom ``surface`` (e.g. the floor) and grouped geoms (e.g. soles).

    ``group_of``: geom id -> group index in ``range(groups)``. Returns (``f_n`` per group [N], >= 0, and the
    first moment ``sum f_n p`` over those contacts [N·m, world, about the origin]): the centre of pressure
    is :func:`centre_of_pressure` of the moment and ``f_n.sum()``.
    """
    fn, moment = np.zeros(groups), np.zeros(3)
    f6 = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        if c.geom1 == surface:
            k = group_of.get(c.geom2)
        elif c.geom2 == surface:
            k = group_of.get(c.geom1)
        else:
            continue
        if k is None:
            continue
        mujoco.mj_contactForce(model, data, i, f6)
        f = f6[0]  # normal component (contact frame: normal first)
        fn[k] += f
        moment += f * c.pos
    return fn, moment


def centre_of_pressure(moment: np.ndarray, normal_force: float, min_force: float = 1e-9) -> np.ndarray:
    """CoP [m, world] = ``moment / normal_force`` (:func:`normal_loads`); NaN (3) below ``min_force`` [N]."""
    return moment / normal_force if normal_force > min_force else np.full(3, np.nan)


# ---- support polygons --------------------------------------------------------------------------------
class CopWindow:
    """The CoP [m, world] of the contact forces summed over the last ``window_s`` [s] of ticks ``dt`` [s] apart
    (NaN without force): a box's corner contacts come and go tick by tick near an edge, their sum does not."""

    def __init__(self, window_s: float, dt: float):
        self.window: deque = deque(maxlen=max(1, int(round(window_s / dt))))

    def add(self, moment: np.ndarray, force: float) -> np.ndarray:
        """Add one tick's first moment [N·m] and normal force [N] (:func:`normal_loads`); the window's CoP."""
        self.window.append((moment, force))
        return centre_of_pressure(sum(w[0] for w in self.window), sum(w[1] for w in self.window))


def box_corners(model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> list[np.ndarray]:
    """The four corners [m, world] of a box geom's x-y half-sizes, in the plane through its centre."""
    hx, hy = model.geom_size[geom][:2]
    R, p = data.geom_xmat[geom].reshape(3, 3), data.geom_xpos[geom]
    return [p + R @ np.array([sx * hx, sy * hy, 0.0]) for sx in (-1, 1) for sy in (-1, 1)]


def rectangle_margin(corners: np.ndarray, p: np.ndarray) -> float:
    """Signed distance [m] of p (x, y) to the edge of the world-axes bounding rectangle of ``corners`` (> 0 inside)."""
    c = np.asarray(corners)
    lo, hi = c.min(axis=0), c.max(axis=0)
    return float(min(p[0] - lo[0], hi[0] - p[0], p[1] - lo[1], hi[1] - p[1]))


def hull(points: np.ndarray) -> np.ndarray:
    """Convex hull of 2-D points, counter-clockwise, without collinear points (monotone chain)."""
    pts = sorted(map(tuple, points))
    if len(pts) < 3:
        return np.array(pts)

    def half(seq):
        out: list = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def polygon_margin(polygon: np.ndarray, p: np.ndarray) -> float:
    """Signed distance [m] of p to the nearest edge line of a counter-clockwise convex polygon (> 0 inside)."""
    d = math.inf
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0)):
        e = b - a
        d = min(d, float((e[0] * (p[1] - a[1]) - e[1] * (p[0] - a[0])) / np.linalg.norm(e)))
    return d


def flat_sole_rectangle(model: mujoco.MjModel, data: mujoco.MjData, feet: Sequence[str], soles: Sequence[str],
                        flat_tol: float) -> tuple[float, float]:
    """(length, width) [m] of the largest rectangle centred on each sole frame inside its foot mesh's flat bottom.

    ``feet[k]``: the body whose (first) collision mesh touches the floor, ``soles[k]``: the body of its sole frame
    (x forward, z up); ``data``: kinematics computed (e.g. at the home key). The flat bottom: the mesh vertices
    within ``flat_tol`` [m] of the lowest one along the sole's z. The rectangle is symmetric about the sole frame
    (a planar contact's CoP rows are) and the smaller half-extent over the feet is kept.
    """
    hx = hy = math.inf
    for foot, sole in zip(feet, soles, strict=True):
        bid = model.body(foot).id
        geoms = [g for g in range(model.ngeom)
                 if model.geom_bodyid[g] == bid and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH]
        if not geoms:
            raise ValueError(f"foot body {foot!r} has no collision mesh")
        g = geoms[0]
        k = model.geom_dataid[g]
        v = model.mesh_vert[model.mesh_vertadr[k]: model.mesh_vertadr[k] + model.mesh_vertnum[k]]
        w = data.geom_xpos[g] + v @ data.geom_xmat[g].reshape(3, 3).T
        sb = model.body(sole).id
        r = (w - data.xpos[sb]) @ data.xmat[sb].reshape(3, 3)  # sole axes
        bottom = r[r[:, 2] < r[:, 2].min() + flat_tol]
        hx = min(hx, -bottom[:, 0].min(), bottom[:, 0].max())
        hy = min(hy, -bottom[:, 1].min(), bottom[:, 1].max())
    return 2.0 * hx, 2.0 * hy


def contact_friction(model: mujoco.MjModel, surface: str, bodies: Sequence[str]) -> float:
    """Sliding friction of the contacts between geom ``surface`` and the geoms of ``bodies``: MuJoCo takes the
    larger of the two geoms' coefficients; the smallest over the bodies' geoms is returned."""
    s = model.geom(surface).id
    ids = [model.body(b).id for b in bodies]
    mus = [max(model.geom_friction[s][0], model.geom_friction[g][0]) for g in range(model.ngeom)
           if model.geom_bodyid[g] in ids]
    return float(min(mus))
