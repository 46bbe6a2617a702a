"""The examples/ scripts run as a user would run them, and show what they claim (in MuJoCo)."""

import importlib.util
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_examples_are_short():
    for path in EXAMPLES.glob("*.py"):
        assert len(path.read_text().splitlines()) <= 60, path.name


def test_free_floating_arm_example():
    # reactionless motion leaves the base still in MuJoCo (measured 5e-9 deg in 1 s); the same joint speed
    # on the shoulder alone turns it by degrees (1.7 deg). 1e-6 deg is far above integration round-off and
    # far below any motion outside the RNS at this speed.
    out = _load("free_floating_arm").main(1.0)
    assert out["reactionless_deg"] < 1e-6
    assert out["shoulder_only_deg"] > 0.5


def test_macro_mini_damping_example():
    # inertial damping by the mini arm: after 8 s (2.4 periods of the slowest macro mode) the macro
    # deflection must be a clear fraction of the undamped one — at most half (measured 0.39 vs 1.82 mrad);
    # the file's own joint dampers are weak, so undamped the amplitude stays above 80 % (measured 91 %).
    out = _load("macro_mini_damping").main(8.0)
    (a0, a_damped), (_, a_still) = out["damped"], out["mini_held_still"]
    assert a_still > 0.8 * a0  # the springs barely damp themselves
    assert a_damped < 0.5 * a_still


def test_humanoid_balance_example():
    # Talos on its two soles, CoM over the feet then a soft posture, under a 0.5 s push on the torso's back.
    # 40 N: the soles rock (measured 1.5 deg) and settle, the CoM comes back (0.9 mm): a sole tilting past 5 deg
    # would be a foot rolling over its edge, 1 cm of CoM offset a step it did not take. 80 N is beyond this
    # stack (no lean against the push): MuJoCo shows the robot tipping (measured 30 deg of sole tilt).
    ex = _load("humanoid_balance")
    held = ex.main(40.0)
    assert held["nan_ticks"] == 0 and held["infeasible_ticks"] == 0
    assert held["sole_tilt_max_deg"] < 5.0 and held["com_offset_final_m"] < 0.01
    assert ex.main(80.0)["sole_tilt_max_deg"] > 10.0


def test_wiping_hand_example():
    # The cleaning robot's ball hand slides 30 mm down the wall pressing 5 N. MuJoCo's contact force on the
    # ball, averaged after the 0.3 s force ramp and the 0.5 s start, is within 5 % of 5 N (measured 4.99 N: the
    # soft contact's sink is damped by the contact's kd); the ball centre ends within 1 mm of 30 mm lower
    # (measured 30.0 mm; the line's own minimum-jerk end is reached at 2.5 s).
    out = _load("wiping_hand").main(2.5)
    assert out["nan_ticks"] == 0
    assert abs(out["normal_force_mean_N"] - 5.0) < 0.25
    assert abs(out["drop_m"] - 0.030) < 1e-3
