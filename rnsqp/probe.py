"""What MuJoCo applied that the controller did not plan: joint-limit forces and unplanned contacts.

After every physics step the runner asks :class:`ConstraintProbe` which of MuJoCo's constraint rows carry
force (``data.efc_force != 0``):

* a row of type ``mjCNSTR_LIMIT_JOINT`` is a joint-limit force. The controller never plans one (its
  joint-limit rows keep the joints inside the range, where MuJoCo's limit is inactive), so every such
  row is unplanned; it names the joint;
* a contact row (frictionless, pyramidal or elliptic) is unplanned unless one of the two bodies in
  contact carries a contact the controller planned (a frame of ``controller.contact_frames``: a site's
  or a body's frame; the body it is attached to counts, and so does every body welded to that one —
  e.g. Talos's ``left_sole_link``, a fixed child of the ankle link whose mesh touches the floor). It names
  the two bodies.

Both feed the runner's per-tick log (``unplanned_limit``, ``unplanned_contact``) and metrics
(``unplanned_limit_ticks``, ``unplanned_contact_ticks``, and the names with their tick counts).
"""

from __future__ import annotations

import mujoco
import numpy as np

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
