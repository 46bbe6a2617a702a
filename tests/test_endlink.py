"""RNS w.r.t. a chosen link (Sect. 5): the change of coordinates equals a model re-rooted at that link.

A random spatial serial chain B - j1 - ... - jn - A is written as MJCF twice: rooted at B (free joint
on B) and re-rooted at A (free joint on A, the joints in reverse order). The end-link coordinates of
rnsqp.endlink on the first must give the inertia and bias of the second, term by term.
"""

import numpy as np
import pinocchio as pin
import pytest

import rnsqp
from rnsqp.endlink import EndLinkModel
from rnsqp.rns import reactionless_projector

N = 5


def _chain(rng):
    links = []
    for i in range(N + 1):
        R = pin.Quaternion(*rng.normal(size=4)).normalized().matrix() if i else np.eye(3)
        links.append(dict(
            pose=pin.SE3(R, rng.uniform(-0.3, 0.3, 3) if i else np.zeros(3)),  # relative to parent, at q=0
            axis=(lambda a: a / np.linalg.norm(a))(rng.normal(size=3)),
            mass=rng.uniform(0.5, 3.0),
            com=rng.uniform(-0.1, 0.1, 3),
            inertia=rng.uniform(0.02, 0.03, 3),  # principal moments: triangle inequality holds
        ))
    return links


def _body(name, pose, link, joint_xml, inner=""):
    p, q = pose.translation, pin.Quaternion(pose.rotation)
    return (f'<body name="{name}" pos="{p[0]} {p[1]} {p[2]}" quat="{q.w} {q.x} {q.y} {q.z}">{joint_xml}'
            f'<inertial pos="{link["com"][0]} {link["com"][1]} {link["com"][2]}" mass="{link["mass"]}" '
            f'diaginertia="{link["inertia"][0]} {link["inertia"][1]} {link["inertia"][2]}"/>'
            f'{inner}</body>')


def _write_models(tmp_path, links):
    # world poses of each body frame at q = 0
    W = [links[0]["pose"]]
    for l in links[1:]:
        W.append(W[-1] * l["pose"])
    # rooted at B = body 0; joint i sits at body i's origin, axis in body i's frame
    inner = ""
    for i in range(N, 0, -1):
        a = links[i]["axis"]
        inner = _body(f"L{i}", links[i]["pose"], links[i], f'<joint name="j{i}" type="hinge" axis="{a[0]} {a[1]} {a[2]}"/>', inner)
    fwd = _body("L0", W[0], links[0], '<freejoint name="root"/>', inner)
    # re-rooted at A = body N: body i-1 hangs from body i through joint i, declared in body i-1's frame
    inner = ""
    for i in range(1, N + 1):
        rel = W[i].inverse() * W[i - 1]  # pose of body i-1 in body i
        jpos = (W[i - 1].inverse() * W[i]).translation  # joint i (origin of body i) in body i-1
        ax = -(W[i - 1].rotation.T @ W[i].rotation @ links[i]["axis"])  # reversed joint: minus the axis
        joint = f'<joint name="r{i}" type="hinge" pos="{jpos[0]} {jpos[1]} {jpos[2]}" axis="{ax[0]} {ax[1]} {ax[2]}"/>'
        inner = _body(f"L{i-1}", rel, links[i - 1], joint, inner)
    rev = _body(f"L{N}", W[N], links[N], '<freejoint name="rootA"/>', inner)
    head = '<mujoco><compiler angle="radian"/><option gravity="0 0 -9.81"/><worldbody>'
    pf, pr = tmp_path / "fwd.xml", tmp_path / "rev.xml"
    pf.write_text(head + fwd + "</worldbody></mujoco>")
    pr.write_text(head + rev + "</worldbody></mujoco>")
    return pf, pr


def test_endlink_coordinates_equal_a_rerooted_model(tmp_path, rng):
    links = _chain(rng)
    pf, pr = _write_models(tmp_path, links)
    fwd, rev = rnsqp.System.from_file(pf), rnsqp.System.from_file(pr)
    el = EndLinkModel(fwd, f"L{N}")
    for _ in range(5):
        st = fwd.random_state(rng)
        e = el.dynamics(st.q, st.v)
        w = el.to_endlink_velocity(st.q, st.v)
        # the same physical state in the re-rooted model: A's world pose, joints reversed in order
        pose_A = (fwd.dynamics(st.q, st.v)).frame_placement(f"L{N}")
        qr = np.concatenate([pin.SE3ToXYZQUAT(rev.model.jointPlacements[1].inverse() * pose_A), st.q[7:][::-1]])
        vr = np.concatenate([w[:6], w[6:][::-1]])
        dr = rev.dynamics(qr, vr)
        perm = np.r_[0:6, 6 + np.arange(N)[::-1]]
        Mr = dr.M[np.ix_(perm, perm)]
        np.testing.assert_allclose(e.M, Mr, rtol=1e-9, atol=1e-10 * np.abs(Mr).max())
        np.testing.assert_allclose(e.h, dr.h[perm], rtol=1e-8, atol=1e-9 * np.abs(dr.h).max())
        # the end-link RNS: joint motions in ker M_Am leave the CRB momentum at A untouched
        P = reactionless_projector(e.M_Am)
        assert np.abs(e.M_Am @ P).max() < 1e-10 * np.abs(e.M_Am).max()


def test_endlink_of_unknown_link_is_a_clear_error():
    with pytest.raises(KeyError, match="no link/frame 'nowhere'"):
        EndLinkModel(rnsqp.load("endlink-planar"), "nowhere")


def test_endlink_rns_of_a_fixed_base_arm():
    # S5's planar arm: B (the ground link) is made floating; the end-link coupling inertia's kernel
    # holds joint motions that leave the end-link's CRB momentum untouched. With A fixed the
    # manipulator block M_m is the chain's inertia seen from A: positive semi-definite, singular in
    # exactly one direction (joint a1 then only moves B, the ground link, which has no mass).
    system = rnsqp.load("endlink-planar")
    el = EndLinkModel(system, system.partition("endlink").link)
    st = system.keyframe()
    e = el.dynamics(st.q, np.zeros(system.nv))
    assert e.M.shape == (6 + system.nv, 6 + system.nv)
    np.testing.assert_allclose(e.M, e.M.T, atol=1e-12)
    eig = np.linalg.eigvalsh(e.M_m)
    assert eig.min() > -1e-12 and np.sum(eig < 1e-9) == 1
    P = reactionless_projector(e.M_Am)
    assert np.abs(e.M_Am @ P).max() < 1e-10 * np.abs(e.M_Am).max()


def _crba_counter(monkeypatch):
    """Count pin.crba calls per Pinocchio model size (nv) while the test runs."""
    counts: dict[int, int] = {}
    crba = pin.crba

    def counting(model, data, q, *args):
        counts[model.nv] = counts.get(model.nv, 0) + 1
        return crba(model, data, q, *args)

    monkeypatch.setattr(pin, "crba", counting)
    return counts


@pytest.mark.parametrize("mode", ["qp", "closed-form"])
def test_one_crba_per_model_per_tick_on_the_endlink_stack(monkeypatch, mode):
    # S5's stack (end-link task, reactionless task, Eq. 37 law) shares one EndLinkTerms per tick through
    # ctx.endlink: one CRBA of the 4-DOF arm (the tick's Dynamics) and one of the 10-DOF floating chain
    # (B hung under a free-flyer), whatever the number of tasks and laws that read them (it was 1 + 3)
    from sims import endlink as S

    spec = S.PATHS["inner"]
    system = S.scenario_system(spec)
    ctrl, _ = S.make_controller(system, spec, mode)
    st = S.initial_state(system, spec)
    ctrl.step(st)  # binding and the first solve outside the count
    counts = _crba_counter(monkeypatch)
    for _ in range(3):
        ctrl.step(st)
    assert counts == {system.nv: 3, system.nv + 6: 3}


def test_one_crba_per_tick_for_a_free_base_endlink(monkeypatch):
    # S7 (B free): the end-link model is the system's own, so the end-link terms reuse the tick's M and h
    from sims import cleaning as C

    setup = C.build("closed-form")
    st = setup.system.keyframe()
    setup.controller.step(st)
    counts = _crba_counter(monkeypatch)
    for _ in range(3):
        setup.controller.step(st)
    assert counts == {setup.system.nv: 3}


def test_endlink_memo_is_shared_and_rejects_another_robot():
    # ctx.endlink(model) returns the same terms for every EndLinkModel of the link on one tick (one CRBA),
    # and refuses a model of another System (its M would belong to another robot)
    from sims import endlink as S

    spec = S.PATHS["inner"]
    system, other = S.scenario_system(spec), S.scenario_system(spec)
    ctrl, _ = S.make_controller(system, spec, "qp")
    ctx = ctrl.context(S.initial_state(system, spec))
    a, b = EndLinkModel(system, "endlink"), EndLinkModel(system, "endlink")
    assert ctx.endlink(a) is ctx.endlink(b)
    np.testing.assert_array_equal(ctx.endlink(a).M_Am, a.dynamics(ctx.state.q, ctx.state.v).M_Am)
    with pytest.raises(rnsqp.TaskError, match="another|endlink-planar"):
        ctx.endlink(EndLinkModel(other, "endlink"))
