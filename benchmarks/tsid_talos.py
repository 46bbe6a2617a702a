"""Peer benchmark: TSID's inverse-dynamics tick on Talos, on the same stack as `rnsqp bench`'s talos case.

    .venv/bin/python benchmarks/tsid_talos.py [--json FILE] [--ticks N]

TSID's wheels need Pinocchio 4.0 and cannot share the project's environment (Pinocchio 3.8 for PlaCo),
so the script has two halves:

* outer (any Python 3.11, stdlib only): creates or reuses `benchmarks/.tsid-venv` -- a stamp file
  records the pinned versions, so the ~4-minute build (libtsid is compiled from source) happens once --
  then re-runs this file inside that venv with `--inner`;
* inner (in the TSID venv): builds the problem with TSID's Python API, times the tick and writes the
  `{"name": "talos", "variant": "tsid", ...}` case into the JSON shared with `rnsqp bench` (an existing
  talos/tsid case is replaced, the other cases are kept).

A tick is what a controller pays per control period: `computeProblemData(t, q, v)` + `solve` + reading
the accelerations and torques, at the fixed start state (not integrated: every tick solves the same
problem; TSID's warm state is allowed). Timings are measured, never asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

# --- same stack as rnsqp bench's talos case ---------------------------------------------------------
URDF_NAME = "talos_reduced.urdf"           # example-robot-data talos_data/robots/, free-flyer base
SRDF_NAME = "talos.srdf"                   # talos_data/srdf/, group_state "half_sitting"
REFERENCE_POSTURE = "half_sitting"
CONTACT_FRAMES = ("left_sole_link", "right_sole_link")
FOOT_HALF_LENGTH = 0.10                    # m, along the sole frame's x (foot 0.20 m long)
FOOT_HALF_WIDTH = 0.05                     # m, along the sole frame's y (foot 0.10 m wide)
CONTACT_NORMAL = (0.0, 0.0, 1.0)           # +z of the sole frame (world up); sole at the frame origin
FRICTION_MU = 0.3
MIN_NORMAL_FORCE = 1.0                     # N
MAX_NORMAL_FORCE = 1500.0                  # N
CONTACT_KP, CONTACT_KD = 0.0, 0.0          # pure no-acceleration constraint
COM_OFFSET = (0.0, 0.02, -0.02)            # m, target = start CoM + offset (world)
COM_KP, COM_KD, COM_WEIGHT = 100.0, 20.0, 1.0
HAND_FRAMES = ("gripper_right_base_link", "arm_right_7_link")  # first that exists
HAND_OFFSET = (0.10, 0.0, 0.10)            # m, target = start pose translated in world axes
HAND_KP, HAND_KD, HAND_WEIGHT = 100.0, 20.0, 1.0
POSTURE_KP = 10.0
POSTURE_KD = 2.0 * 10.0 ** 0.5
POSTURE_WEIGHT = 1e-3
N_ACTUATED = 32                            # posture on all actuated joints; torque bounds = URDF effort
WARMUP_TICKS = 200
MIN_TICKS = 2000
BLOCK = 200
# ------------------------------------------------------------------------------------------------------

# TSID-only (not part of the shared stack): weight of its contact-force regularisation, TSID's default.
# It cannot be 0: each foot has 12 point-force variables for a 6-D wrench, so without it the QP Hessian
# is singular in the forces.
FORCE_REG_WEIGHT = 1e-5

HERE = Path(__file__).resolve().parent
VENV = HERE / ".tsid-venv"
PINS = {"libpinocchio": "4.0.0", "pin": "4.0.0"}                  # the build must link the venv's Pinocchio
PACKAGES = ("pin==4.0.0", "tsid==1.10.0", "example-robot-data==6.0.0")
STAMP = VENV / "rnsqp-tsid-stamp.json"
STEP_TSID = "pip install pin + tsid (builds libtsid from source, ~4 min)"
DEFAULT_JSON = Path("out/bench.json")     # pass `rnsqp bench`'s file with --json to add to it


# ======================================================================================== outer half


class BuildError(RuntimeError):
    """The TSID venv could not be built; the message names the failed step."""


def _venv_python() -> Path:
    return VENV / "bin" / "python"


def _wanted_stamp() -> dict:
    return {"python": f"{sys.version_info.major}.{sys.version_info.minor}", "pins": PINS, "packages": list(PACKAGES)}


def _run_step(step: str, cmd: list[str], env: dict[str, str], log: Path) -> None:
    print(f"[tsid-venv] {step} ...", flush=True)
    t0 = time.perf_counter()
    with log.open("a") as fh:
        fh.write(f"\n### {step}: {' '.join(cmd)}\n")
        fh.flush()
        rc = subprocess.call(cmd, env=env, stdout=fh, stderr=subprocess.STDOUT)
    if rc != 0:
        tail = log.read_text(errors="replace").splitlines()[-25:]
        raise BuildError(f"TSID venv build failed at step '{step}' (exit {rc}); full log: {log}\n" + "\n".join(tail))
    print(f"[tsid-venv] {step}: done in {time.perf_counter() - t0:.0f} s", flush=True)


def _read_stamp() -> dict:
    try:
        return json.loads(STAMP.read_text())
    except (OSError, json.JSONDecodeError):
        return {}


def _mark_done(step: str) -> None:
    stamp = _read_stamp()
    stamp.setdefault("spec", _wanted_stamp())
    stamp.setdefault("done", []).append(step)
    STAMP.write_text(json.dumps(stamp, indent=1))


def ensure_venv(rebuild: bool = False) -> Path:
    """Create (once) the TSID venv and return its python.

    The stamp records the pinned spec and each finished step: a venv with the same spec is reused (a
    build interrupted after libtsid resumes at its first unfinished step); any other venv is rebuilt
    from empty.
    """
    stamp = _read_stamp()
    # Resume only past the libtsid build: a half-done `pip install` may have left libpinocchio behind,
    # and libtsid cannot be built beside it.
    resumable = stamp.get("spec") == _wanted_stamp() and STEP_TSID in stamp.get("done", [])
    if rebuild or not resumable or not _venv_python().exists():
        if VENV.exists():
            # A differently pinned or unknown venv: libtsid must be built into an empty one
            # (building beside an installed libpinocchio fails on Eigen3).
            import shutil

            print(f"[tsid-venv] removing {VENV} (stamp missing or different)", flush=True)
            shutil.rmtree(VENV)
        stamp = {}
    done = set(stamp.get("done", []))
    base = getattr(sys, "_base_executable", sys.executable)  # a venv is made from the base interpreter
    log = HERE / ".tsid-venv-build.log"
    env = dict(os.environ, OMP_NUM_THREADS="1", PIP_DISABLE_PIP_VERSION_CHECK="1")
    env.pop("PYTHONPATH", None)
    py = str(_venv_python())
    constraint = VENV / "constraints-tsid.txt"
    env["PIP_CONSTRAINT"] = str(constraint)
    steps = [
        ("create venv", [base, "-m", "venv", str(VENV)]),
        (STEP_TSID, [py, "-m", "pip", "install", "--no-cache-dir", *PACKAGES[:2]]),
        ("pip install example-robot-data", [py, "-m", "pip", "install", "--no-cache-dir", PACKAGES[2]]),
        ("import check", [py, str(Path(__file__).resolve()), "--inner-check"]),
    ]
    for step, cmd in steps:
        if step in done:
            continue
        if step == "create venv":
            log.write_text("")
        _run_step(step, cmd, env, log)
        if step == "create venv":
            constraint.write_text("".join(f"{k}=={v}\n" for k, v in PINS.items()))
        _mark_done(step)
    return _venv_python()


def outer(args: argparse.Namespace) -> int:
    try:
        py = ensure_venv(rebuild=args.rebuild)
    except BuildError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    env = dict(os.environ, OMP_NUM_THREADS="1")
    env.pop("PYTHONPATH", None)  # nothing of the project's environment (Pinocchio 3.8) may leak in
    cmd = [str(py), str(Path(__file__).resolve()), "--inner", "--json", str(Path(args.json).resolve()),
           "--ticks", str(args.ticks)]
    rc = subprocess.call(cmd, env=env)
    if rc < 0:
        print(f"error: the TSID run inside {VENV} died of signal {-rc} (a Pinocchio/TSID ABI mismatch "
              f"segfaults at RobotWrapper: try --rebuild)", file=sys.stderr)
        return 3
    return rc


# ======================================================================================== inner half


def _talos_paths() -> tuple[Path, Path, Path]:
    """(urdf, srdf, package dir) of example-robot-data's Talos inside the TSID venv."""
    import sysconfig

    # The example-robot-data wheel ships data only (no Python module), under the cmeel prefix.
    share = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share"
    if not (share / "example-robot-data").is_dir():
        raise FileNotFoundError(f"example-robot-data not installed in the TSID venv (no {share / 'example-robot-data'})")
    talos = share / "example-robot-data" / "robots" / "talos_data"
    urdf, srdf = talos / "robots" / URDF_NAME, talos / "srdf" / SRDF_NAME
    for f in (urdf, srdf):
        if not f.is_file():
            raise FileNotFoundError(f"Talos file missing: {f}")
    # package://talos_data/... resolves against the folder that holds talos_data
    return urdf, srdf, share / "example-robot-data" / "robots"


def _constant_sample(tsid, name: str, value):
    """A TrajectorySample holding `value` (vector or SE3) with zero velocity and acceleration."""
    import pinocchio as pin

    traj = tsid.TrajectorySE3Constant(name, value) if isinstance(value, pin.SE3) else \
        tsid.TrajectoryEuclidianConstant(name, value)
    return traj.computeNext()


def build_problem():
    """Talos in half_sitting with both soles on z = 0 and the shared task stack, in TSID.

    Returns a dict with the formulation, the solver, the start state and what the report needs.
    """
    import numpy as np
    import pinocchio as pin
    import tsid

    urdf, srdf, pkg = _talos_paths()
    robot = tsid.RobotWrapper(str(urdf), [str(pkg)], pin.JointModelFreeFlyer(), False)
    model = robot.model()
    if robot.na != N_ACTUATED:
        raise ValueError(f"{urdf.name}: TSID sees {robot.na} actuated joints, the stack expects {N_ACTUATED}")
    pin.loadReferenceConfigurations(model, str(srdf), False)
    if REFERENCE_POSTURE not in model.referenceConfigurations:
        raise KeyError(f"{srdf}: no group_state '{REFERENCE_POSTURE}'")
    q = np.array(model.referenceConfigurations[REFERENCE_POSTURE], dtype=float)
    q[0:3] = 0.0
    q[3:7] = (0.0, 0.0, 0.0, 1.0)  # base orientation identity (x, y, z, w)
    v = np.zeros(robot.nv)

    missing = [f for f in CONTACT_FRAMES if not model.existFrame(f)]
    if missing:
        raise KeyError(f"{urdf.name}: contact frame(s) {missing} not found")
    hand = next((f for f in HAND_FRAMES if model.existFrame(f)), None)
    if hand is None:
        raise KeyError(f"{urdf.name}: none of the hand frames {HAND_FRAMES} exists")

    # Soles at z = 0: shift the base down by the soles' mean height (they are level in half_sitting).
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    sole_z = [data.oMf[model.getFrameId(f)].translation[2] for f in CONTACT_FRAMES]
    q[2] = -float(np.mean(sole_z))
    sole_z_spread = float(max(sole_z) - min(sole_z))
    # TSID takes the contact normal in the sole frame: report how far that is from world +z.
    sole_tilt = max(float(np.linalg.norm(pin.log3(data.oMf[model.getFrameId(f)].rotation))) for f in CONTACT_FRAMES)

    invdyn = tsid.InverseDynamicsFormulationAccForce("tsid-talos", robot, False)
    invdyn.computeProblemData(0.0, q, v)
    d = invdyn.data()

    # Contacts: hard (level 0) 6-D flat contacts, four corner points at the sole frame's origin plane.
    hl, hw = FOOT_HALF_LENGTH, FOOT_HALF_WIDTH
    corners = np.array([[hl, hl, -hl, -hl], [hw, -hw, hw, -hw], [0.0, 0.0, 0.0, 0.0]])
    contacts = []
    for f in CONTACT_FRAMES:
        c = tsid.Contact6d("contact_" + f, robot, f, corners, np.array(CONTACT_NORMAL),
                           FRICTION_MU, MIN_NORMAL_FORCE, MAX_NORMAL_FORCE)
        c.setKp(CONTACT_KP * np.ones(6))
        c.setKd(CONTACT_KD * np.ones(6))
        c.setReference(robot.framePosition(d, model.getFrameId(f)))
        invdyn.addRigidContact(c, FORCE_REG_WEIGHT)
        contacts.append(c)

    com0 = np.array(robot.com(d))
    com = tsid.TaskComEquality("com", robot)
    com.setKp(COM_KP * np.ones(3))
    com.setKd(COM_KD * np.ones(3))
    com.setReference(_constant_sample(tsid, "com_ref", com0 + np.array(COM_OFFSET)))
    invdyn.addMotionTask(com, COM_WEIGHT, 1, 0.0)

    hand_task = tsid.TaskSE3Equality("hand", robot, hand)
    hand_task.setKp(HAND_KP * np.ones(6))
    hand_task.setKd(HAND_KD * np.ones(6))
    pose0 = robot.framePosition(d, model.getFrameId(hand))
    target = pin.SE3(pose0.rotation.copy(), pose0.translation + np.array(HAND_OFFSET))
    hand_task.setReference(_constant_sample(tsid, "hand_ref", target))
    invdyn.addMotionTask(hand_task, HAND_WEIGHT, 1, 0.0)

    posture = tsid.TaskJointPosture("posture", robot)
    posture.setKp(POSTURE_KP * np.ones(robot.na))
    posture.setKd(POSTURE_KD * np.ones(robot.na))
    posture.setReference(_constant_sample(tsid, "posture_ref", q[7:].copy()))
    invdyn.addMotionTask(posture, POSTURE_WEIGHT, 1, 0.0)

    effort = np.array(model.effortLimit, dtype=float)[-robot.na:]  # actuated joints (after the free flyer)
    if not np.all(effort > 0):
        bad = [model.names[j] for j in range(2, model.njoints) if effort[model.joints[j].idx_v - 6] <= 0]
        raise ValueError(f"{urdf.name}: joints without a positive effort limit: {bad}")
    bounds = tsid.TaskActuationBounds("torque_bounds", robot)
    bounds.setBounds(-effort, effort)
    invdyn.addActuationTask(bounds, 1.0, 0, 0.0)  # level 0: hard inequality

    solver = tsid.SolverHQuadProgFast("hqp")
    solver.resize(invdyn.nVar, invdyn.nEq, invdyn.nIn)
    # The formulation keeps only references to its tasks and contacts: they must outlive it.
    return {"invdyn": invdyn, "solver": solver, "q": q, "v": v, "robot": robot, "hand": hand,
            "keep_alive": (contacts, com, hand_task, posture, bounds),
            "effort": effort, "sole_z_spread": sole_z_spread, "sole_tilt": sole_tilt, "tsid": tsid, "pin": pin}


def _percentile(sorted_vals: list[float], p: float) -> float:
    """Linear-interpolated percentile of an already sorted list (p in [0, 100])."""
    k = (len(sorted_vals) - 1) * p / 100.0
    lo = int(k)
    hi = min(lo + 1, len(sorted_vals) - 1)
    return sorted_vals[lo] + (sorted_vals[hi] - sorted_vals[lo]) * (k - lo)


def time_ticks(prob: dict, ticks: int) -> dict:
    """Time `ticks` full ticks (after the warm-up) in blocks; return timings [us] and the last tick."""
    import numpy as np

    invdyn, solver, q, v = prob["invdyn"], prob["solver"], prob["q"], prob["v"]
    clock = time.perf_counter

    def tick():
        hqp = invdyn.computeProblemData(0.0, q, v)
        sol = solver.solve(hqp)
        return sol, invdyn.getAccelerations(sol), invdyn.getActuatorForces(sol)

    for _ in range(WARMUP_TICKS):
        sol, ddq, tau = tick()
    if sol.status != 0:
        raise RuntimeError(f"TSID's QP failed at the start state (HQPOutput.status = {sol.status})")

    tick_us: list[float] = []
    solve_us: list[float] = []
    for _ in range(ticks // BLOCK):
        for _ in range(BLOCK):
            t0 = clock()
            sol, ddq, tau = tick()
            tick_us.append((clock() - t0) * 1e6)
        # solve-only timing on the same problem, interleaved by block so slow spells hit both alike
        hqp = invdyn.computeProblemData(0.0, q, v)
        for _ in range(BLOCK):
            t0 = clock()
            solver.solve(hqp)
            solve_us.append((clock() - t0) * 1e6)
    if sol.status != 0:
        raise RuntimeError(f"TSID's QP failed during timing (HQPOutput.status = {sol.status})")
    s_tick, s_solve = sorted(tick_us), sorted(solve_us)
    block_medians = [sorted(tick_us[i:i + BLOCK])[BLOCK // 2] for i in range(0, len(tick_us), BLOCK)]
    fz = {f: float(np.sum(invdyn.getContactForce("contact_" + f, sol).reshape(-1, 3)[:, 2]))
          for f in CONTACT_FRAMES}
    return {"contact_fz": fz, "tick_us_median": _percentile(s_tick, 50), "tick_us_p99": _percentile(s_tick, 99),
            "solve_us_median": _percentile(s_solve, 50), "block_medians_us": block_medians,
            "ticks": len(tick_us), "ddq": np.asarray(ddq, dtype=float), "tau": np.asarray(tau, dtype=float)}


def _load_bench(path: Path) -> dict:
    """The shared bench JSON (an empty one if the file does not exist yet)."""
    doc = {"cases": [], "ratios": {}}
    if path.exists():
        try:
            doc = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}: not valid JSON ({exc}); refusing to overwrite it") from exc
        if not isinstance(doc, dict) or not isinstance(doc.get("cases", []), list):
            raise ValueError(f"{path}: expected an object with a 'cases' list")
        doc.setdefault("cases", [])
        doc.setdefault("ratios", {})
    return doc


def write_case(path: Path, case: dict) -> None:
    """Put `case` into the shared bench JSON, replacing a case of the same name and variant."""
    doc = _load_bench(path)
    doc["cases"] = [c for c in doc["cases"]
                    if not (c.get("name") == case["name"] and c.get("variant") == case["variant"])]
    doc["cases"].append(case)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1) + "\n")
    tmp.replace(path)


def inner(args: argparse.Namespace) -> int:
    try:
        _load_bench(Path(args.json))  # a broken JSON fails before the work, not after
        return _inner(args)
    except (OSError, ValueError, KeyError, RuntimeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1


def _inner(args: argparse.Namespace) -> int:
    import numpy as np

    prob = build_problem()
    robot, pin, tsid = prob["robot"], prob["pin"], prob["tsid"]
    print(f"tsid-talos: hand frame '{prob['hand']}'"
          + ("" if prob["hand"] == HAND_FRAMES[0] else f" ('{HAND_FRAMES[0]}' not in the URDF)"), flush=True)
    res = time_ticks(prob, args.ticks)
    ddq, tau = res["ddq"], res["tau"]
    if ddq.shape != (robot.nv,) or tau.shape != (N_ACTUATED,):
        raise RuntimeError(f"unexpected sizes: ddq {ddq.shape} (nv {robot.nv}), tau {tau.shape} ({N_ACTUATED})")
    binding = int(np.sum(np.abs(tau) >= prob["effort"] * (1 - 1e-9)))
    from importlib.metadata import version

    notes = (f"TSID {version('tsid')} / Pinocchio {pin.__version__}, SolverHQuadProgFast; "
             f"InverseDynamicsFormulationAccForce with contacts hard (level 0, Kp = Kd = 0, "
             f"force regularisation weight {FORCE_REG_WEIGHT:g}; friction as TSID's 4-facet pyramid "
             f"|f_x|, |f_y| <= mu f_z at each of the 4 sole corners, min/max on the foot's total f_z), "
             f"torque bounds hard (level 0), "
             f"CoM / hand '{prob['hand']}' / posture weighted in level 1; tick = computeProblemData + solve "
             f"+ getAccelerations + getActuatorForces at a fixed state; {res['ticks']} ticks after "
             f"{WARMUP_TICKS} warm-up, blocks of {BLOCK}; OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', '')}; "
             f"soles' height spread in half_sitting {prob['sole_z_spread']:.1e} m, sole tilt from world "
             f"(contact normal is +z of the sole frame) {prob['sole_tilt']:.1e} rad; "
             f"{binding} torque bound(s) active")
    case = {"name": "talos", "variant": "tsid",
            "tick_us_median": round(res["tick_us_median"], 2), "tick_us_p99": round(res["tick_us_p99"], 2),
            "solve_us_median": round(res["solve_us_median"], 2), "ticks": res["ticks"], "nv": int(robot.nv),
            "hand_frame": prob["hand"], "contact_fz_N": {k: round(x, 3) for k, x in res["contact_fz"].items()},
            "block_medians_us": [round(b, 2) for b in res["block_medians_us"]],
            "load_avg_1min": round(os.getloadavg()[0], 2),  # p99 is preemption-bound on a busy host
            "ddq": [float(x) for x in ddq], "tau": [float(x) for x in tau], "notes": notes}
    out = Path(args.json)
    write_case(out, case)
    print(f"tsid-talos: tick median {case['tick_us_median']:.1f} us, p99 {case['tick_us_p99']:.1f} us, "
          f"solve-only median {case['solve_us_median']:.1f} us over {res['ticks']} ticks "
          f"(nv {robot.nv}, hand {prob['hand']}) -> {out}", flush=True)
    return 0


# ============================================================================================== main


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=str(DEFAULT_JSON), help="JSON shared with `rnsqp bench` (created if absent)")
    ap.add_argument("--ticks", type=int, default=MIN_TICKS, help=f"timed ticks (>= {MIN_TICKS}, multiple of {BLOCK})")
    ap.add_argument("--rebuild", action="store_true", help="rebuild the TSID venv even if its stamp matches")
    ap.add_argument("--inner", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--inner-check", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.ticks < MIN_TICKS or args.ticks % BLOCK:
        ap.error(f"--ticks {args.ticks}: need at least {MIN_TICKS} timed ticks, in whole blocks of {BLOCK}")
    if args.inner_check:  # last build step: the venv imports TSID + Pinocchio 4.0 and finds Talos
        import pinocchio
        import tsid  # noqa: F401

        print("pinocchio", pinocchio.__version__, "talos", _talos_paths()[0])
        return 0 if pinocchio.__version__ == PINS["pin"] else 1
    if args.inner:
        return inner(args)
    return outer(args)


if __name__ == "__main__":
    sys.exit(main())
