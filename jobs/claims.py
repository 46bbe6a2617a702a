"""What each scenario shows: the paper's claim, the targets that decide it, the plots that show it.

One data table (:data:`CLAIMS`, scenario name -> :class:`Claim`) read by ``rnsqp run all`` (the HTML
report) and ``rnsqp compare`` (the regression gate). The scenario modules stay as they are; a scenario
with no entry here is still run and reported, with its own ``targets`` text and no verdict.

A :class:`Target` is a predicate on one metric of one controller's run: ``value(controller) OP bound``,
the bound either a number or ``factor x`` another controller's value of the same metric (``of``).
``full_only`` targets need the full-length run (a bisection, a 10 s amplitude): a quick run marks them
"not decided" instead of guessing.

``better``: metric -> "lower", "higher" or "|lower|" (a signed error: closer to 0), the direction the regression gate reads; metrics not named
here (and every timing metric) are reported by the gate but never fail it. ``floor`` gives a metric's
absolute tolerance for the gate where its value is round-off (e.g. a base attitude of 1e-7 deg).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

_OPS = {"<=": lambda a, b: a <= b, ">=": lambda a, b: a >= b, "==": lambda a, b: a == b,
        "|x|<=": lambda a, b: abs(a) <= b}


@dataclass(frozen=True)
class Target:
    """``metric`` of ``controller``'s run compared by ``op`` with ``bound`` (or ``factor`` x ``of``'s value).

    ``unit``: for display only. ``note``: where the target comes from, if not from the issue.
    """

    metric: str
    controller: str
    op: str
    bound: float | bool | None = None
    of: str | None = None
    factor: float = 1.0
    unit: str = ""
    full_only: bool = False
    note: str = ""

    def __post_init__(self):
        if self.op not in _OPS:
            raise ValueError(f"target {self.metric!r}: unknown op {self.op!r} (have {', '.join(_OPS)})")
        if (self.bound is None) == (self.of is None):
            raise ValueError(f"target {self.metric!r}: give exactly one of bound and of")

    def text(self) -> str:
        """The target as a person reads it, e.g. ``base_attitude_max_deg (qp) <= 0.2 x none``."""
        rhs = f"{self.factor:g} x {self.of}" if self.of else (str(self.bound).lower() if isinstance(self.bound, bool)
                                                             else f"{self.bound:g} {self.unit}".strip())
        return f"{self.metric} ({self.controller}) {self.op} {rhs}"


@dataclass(frozen=True)
class Verdict:
    """The outcome of one target: ``status`` "met", "missed", "not decided" (quick run) or "no data"."""

    target: Target
    status: str
    value: Any
    bound: Any
    detail: str


@dataclass(frozen=True)
class Plot:
    """A comparison plot: log key ``key`` of every controller on one axis, against time.

    ``reduce``: "norm" (row norm of a vector signal), "abs" (largest |component|), an int (one component) or None (as logged);
    ``scale`` multiplies the values (after reduce), ``logy`` a log-scale y axis.
    """

    key: str
    ylabel: str
    reduce: str | int | None = None
    scale: float = 1.0
    logy: bool = False
    title: str = ""
    reference: str | None = None  # a log key drawn dashed in black (the first controller's), e.g. a force reference


@dataclass(frozen=True)
class Claim:
    """One scenario's entry: the paper's claim, its targets (the first is the headline), plots, gate directions.

    ``quick_s``: the simulated duration of ``rnsqp run all --quick`` when the scenario's own quick duration
    is too short to decide the headline (e.g. an amplitude read at 10 s); None keeps the scenario's.
    ``camera``: azimuth and elevation [deg] of the snapshot strip (planar models are drawn from the side).
    """

    scenario: str
    claim: str
    paper: str
    targets: tuple[Target, ...]
    plots: tuple[Plot, ...] = ()
    better: dict[str, str] = field(default_factory=dict)
    floor: dict[str, float] = field(default_factory=dict)
    quick_s: float | None = None
    camera: tuple[float, float] = (135.0, -20.0)


# every scenario: a run that went NaN or had to drop its limits is worse
COMMON_BETTER = {"nan_ticks": "lower", "infeasible_ticks": "lower", "qp_vs_closed_form_max": "lower",
                 "qp_vs_mujoco_closed_form_max": "lower", "qp_vs_mujoco_closed_form_held_max": "lower",
                 "qp_vs_mujoco_closed_form_bound_max": "lower", "qp_vs_mujoco_closed_form_wrench_max": "lower"}
# changes below a floor are round-off, not a regression: the certificates are asserted at 1e-8 of the run's
# largest |q̈| (<= ~50 rad/s² here: space-attitude's 48), so their absolute forms [rad/s², m/s²] are floored at 1e-8 x 100 = 1e-6
# (they sit at 1e-14..3e-9, e.g. cleaning's closed form 2.6e-9, where another order of LAPACK calls moves them)
COMMON_FLOOR = {"qp_vs_closed_form_max": 1e-8, "qp_vs_closed_form_abs_max": 1e-6, "plan_vs_mujoco_max": 1e-8,
                "plan_vs_mujoco_abs_max": 1e-6, "nan_ticks": 0.0, "infeasible_ticks": 0.0,
                # the MuJoCo-matrix reference (rnsqp/sim/mujoco_reference.py): same floors as the certificate above
                "qp_vs_mujoco_closed_form_max": 1e-8, "qp_vs_mujoco_closed_form_abs_max": 1e-6,
                "qp_vs_mujoco_closed_form_held_max": 1e-8, "qp_vs_mujoco_closed_form_bound_max": 1e-8,
                "qp_vs_mujoco_closed_form_bound_abs_max": 1e-6,
                # S7's contact forces against the reference's multipliers, relative as the above
                "qp_vs_mujoco_closed_form_wrench_max": 1e-8}
TIMING_KEYS = ("tick_us", "wall_time_s", "wall_s", "_us_", "solve_time")  # never gated: machines are noisy


def is_timing(metric: str) -> bool:
    return any(k in metric for k in TIMING_KEYS)


def evaluate(target: Target, metrics: dict[str, dict], quick: bool) -> Verdict:
    """Decide ``target`` from ``metrics`` (controller -> that run's metrics.json)."""
    m = metrics.get(target.controller)
    value = None if m is None else m.get(target.metric)
    if target.of is not None:
        ref = metrics.get(target.of, {}).get(target.metric)
        bound = None if ref is None else target.factor * ref
    else:
        ref, bound = None, target.bound
    if target.full_only and quick:  # e.g. recovery after a push that outlasts the quick run
        return Verdict(target, "not decided", value, bound, "needs the full-length run")
    if value is None or bound is None or (isinstance(value, float) and not math.isfinite(value)):
        missing = target.controller if value is None else target.of
        return Verdict(target, "no data", value, bound, f"no value for {target.metric} ({missing})")
    ok = _OPS[target.op](value, bound)
    if target.of is not None:
        detail = f"{format_value(value)} {target.op} {target.factor:g} x {format_value(ref)} = {format_value(bound)}"
    else:
        detail = f"{format_value(value)} {target.op} {format_value(bound)} {target.unit}".strip()
    return Verdict(target, "met" if ok else "missed", value, bound, detail)


def format_value(x, digits: int = 4) -> str:
    """A metric as the reports print it: ``digits`` significant digits, exponent outside [1e-3, 1e4)."""
    if x is None:
        return "–"
    if isinstance(x, bool):
        return str(x).lower()
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        if not math.isfinite(x):
            return str(x)
        return f"{x:.{digits}g}" if (x == 0 or 1e-3 <= abs(x) < 1e4) else f"{x:.{digits - 1}e}"
    if isinstance(x, (list, dict)):
        text = json.dumps(x)
        return text if len(text) < 60 else text[:57] + "..."
    return str(x)


_SPACE_BETTER = {"base_attitude_max_deg": "lower", "base_attitude_final_deg": "lower", "ee_travel_m": "higher",
                 "tool_path_error_max_m": "lower"}
_SPACE_PLOTS = (Plot("base_attitude_deg", "base attitude change [deg]", logy=True,
                     title="base attitude (MuJoCo): reactionless vs plain motion (no RNS)"),
                Plot("tool_pos", "tool position [m]", reduce="norm", title="tool position norm"))

_BALANCE_TARGETS = (
    Target("survived", "qp", "==", True, note="at the scenario's nominal push"),
    Target("foot_tilt_max_deg", "qp", "<=", 0.5, unit="deg"),
    Target("survived", "none", "==", False, note="the push is one a plain posture controller does not survive"),
    Target("max_push_survived_N", "qp", ">=", of="none", factor=1.2, full_only=True),
)
_BALANCE_BETTER = {"survived": "higher", "foot_tilt_max_deg": "lower", "cop_margin_min_m": "higher",
                   "max_push_survived_N": "higher", "recovered": "higher"}
# a CoM lean is mm-scale; below a micrometre it is round-off (it read exactly 0 and then 2.7e-10 m on the
# symmetric lift-leg start when the QP's order of operations changed)
_BALANCE_FLOOR = {"foot_tilt_max_deg": 1e-3, "com_lean_max_m": 1e-6}
_BALANCE_PLOTS = (Plot("foot_tilt_deg", "stance-foot tilt [deg]", reduce="abs", logy=True, title="foot tilt (fell: > 0.5 deg)"),
                  Plot("cop_margin_m", "CoP margin [mm]", scale=1e3, title="CoP distance to the sole's edge"),
                  Plot("com_u_m", "CoM offset [mm]", scale=1e3, title="CoM over the foot axis"))

_UB_TARGETS = (
    Target("base_deflection_dynamic_peak_deg", "qp", "<=", of="none", factor=0.2),
    Target("base_deflection_peak_deg", "qp", "<=", of="none", factor=0.2),
    Target("base_deflection_dynamic_peak_deg", "closed-form", "<=", of="none", factor=0.2),
)
_UB_BETTER = {"base_deflection_dynamic_peak_deg": "lower", "base_deflection_peak_deg": "lower",
              "task_error_final_m": "lower", "task_error_max_m": "lower"}
_UB_PLOTS = (Plot("base_deflection_deg", "base deflection [deg]", reduce="norm", logy=True,
                  title="flexible-base deflection while the right hand reaches 20 cm"),)

_EL_BETTER = {"path_error_rms_mm": "lower", "force_error_rms_N": "lower", "a1_excursion_rad": "lower"}
_EL_PLOTS = (Plot("normal_force", "normal force [N]", reference="normal_force_ref", title="contact force (5 N commanded)"),
             Plot("jacobian_sigma_min", "smallest singular value [m]", title="distance to the singularity"))

_CLEAN_TARGETS = (Target("path_error_rms_mm", "qp", "<=", 1.0, unit="mm"),
                  Target("force_error_rms_N", "qp", "<=", 0.5, unit="N", note="after the 0.5 s transient"),
                  Target("path_error_rms_mm", "closed-form", "<=", 1.0, unit="mm"))
_CLEAN_BETTER = {"path_error_rms_mm": "lower", "force_error_rms_N": "lower", "foot_tilt_max_deg": "lower"}
_CLEAN_PLOTS = (Plot("path_error_mm", "path error [mm]", logy=True, title="hand path error (30 mm line down the wall)"),
                Plot("hand_normal_force_N", "hand normal force [N]", reference="hand_force_ref_N",
                     title="hand force on the wall (Fig. 14)"),
                Plot("cop_mm", "CoP x [mm]", reduce=0, title="centre of pressure under the foot"))

CLAIMS: dict[str, Claim] = {c.scenario: c for c in (
    Claim("space-arm7",
          "Joint motion along the reactionless path (the kernel of the coupling inertia M_bm, Eqs. 10-13) moves "
          "the end effector along the path kinematics predict while imposing no motion on the free-floating base; "
          "a plain end-link controller making the same tool motion without the RNS rotates the base. With the "
          "full base partition the RNS of this 7-DOF arm is 1-D and ~99 % wrist roll: the tool gets 19 mm from "
          "its start (the reactionless path through home allows at most 21 mm before j7's limit; issue 4's 0.10 m "
          "is not reachable), 0.12 m of path over three swings in 16 s.", "Sect. 3.1, Eqs. 10-13, 41; Fig. 1",
          (Target("base_attitude_max_deg", "qp", "<=", 1e-3, unit="deg"),
           Target("base_attitude_max_deg", "closed-form", "<=", 1e-3, unit="deg"),
           Target("base_attitude_max_deg", "qp", "<=", of="none", factor=0.01,
                  note="100x less than the same tool motion without the RNS"),
           Target("tool_path_error_max_m", "qp", "<=", 1e-3, unit="m",
                  note="MuJoCo's tool within 1 mm of the reactionless path (Eq. 13's integral curve, kinematics)"),
           Target("tool_path_error_max_m", "none", "<=", 1e-3, unit="m",
                  note="the baseline makes the same tool motion")),
          _SPACE_PLOTS, _SPACE_BETTER, {"base_attitude_max_deg": 1e-5, "base_attitude_final_deg": 1e-5,
                                        "tool_path_error_max_m": 1e-6}),
    Claim("space-ets7",
          "On an ETS-VII-class arm the orientation-only RNS (dimension n-3 = 3) keeps the satellite's attitude "
          "while the arm moves.", "Sect. 3.1, Eqs. 10-13; Fig. 2",
          (Target("base_attitude_max_deg", "qp", "<=", 1e-3, unit="deg"),
           Target("base_attitude_max_deg", "closed-form", "<=", 1e-3, unit="deg"),
           Target("base_attitude_max_deg", "qp", "<=", of="none", factor=0.01)),
          _SPACE_PLOTS, _SPACE_BETTER, {"base_attitude_max_deg": 1e-5, "base_attitude_final_deg": 1e-5}),
    Claim("space-attitude",
          "The pseudoinverse component of Eq. 18 removes a base attitude error while the RNS component keeps "
          "its null-space motion; without the feedback the error stays.", "Sect. 3.1, Eq. 18",
          (Target("base_attitude_final_deg", "qp", "<=", 0.01, unit="deg", note="1 % of the initial 1 deg"),
           Target("base_attitude_final_deg", "closed-form", "<=", 0.01, unit="deg"),
           Target("base_attitude_final_deg", "none", ">=", 0.5, unit="deg", note="no feedback: the error stays")),
          (Plot("attitude_error_deg", "attitude error [deg]", logy=True, title="base attitude error (1 deg at t = 0)"),),
          {"base_attitude_final_deg": "lower", "attitude_settling_time_s": "lower"},
          {"base_attitude_final_deg": 1e-4}, quick_s=4.0),
    Claim("flexible-base",
          "Inertial damping through the coupling inertia (Eqs. 22-24) adds the damping Eq. 24 predicts to the "
          "base vibration and settles it far faster than the undamped base.", "Sect. 3.2, Eqs. 22-24; Fig. 5",
          (Target("damping_ratio_error_rel", "qp", "|x|<=", 0.10, note="measured vs Eq. 24, relative"),
           Target("damping_ratio_error_rel", "closed-form", "|x|<=", 0.10),
           Target("settling_time_s", "qp", "<=", of="none", factor=0.2, full_only=True,
                  note="the undamped base settles in ~12 s")),
          (Plot("deflection_norm", "base deflection (norm)", logy=True, title="base vibration after release"),),
          {"damping_ratio_error_rel": "|lower|", "settling_time_s": "lower", "damping_ratio_measured": "higher"},
          {"damping_ratio_error_rel": 0.005}, camera=(120.0, -15.0)),
    Claim("macro-mini",
          "The mini arm damps the macro arm's vibration (Eq. 27) during a reactionless swing: the amplitude "
          "at 10 s is a small fraction of the undamped one.", "Sect. 3.3, Eq. 27; Figs. 4, 6",
          (Target("macro_amplitude_ratio_10s", "qp", "<=", of="none", factor=0.1, full_only=True),
           Target("macro_amplitude_ratio_10s", "closed-form", "<=", of="none", factor=0.1, full_only=True)),
          (Plot("macro_deflection_norm_mrad", "macro deflection [mrad]", logy=True, title="macro vibration"),),
          {"macro_amplitude_ratio_10s": "lower", "settling_time_s": "lower"}, {"macro_amplitude_ratio_10s": 1e-3}),
    Claim("upper-body",
          "On a humanoid upper body on a flexible base, the compensating left arm (Eq. 30) keeps the base "
          "deflection a fraction of the uncompensated reach's.", "Sect. 4.3, Eq. 30; Figs. 3, 7",
          _UB_TARGETS, _UB_PLOTS, _UB_BETTER, {"base_deflection_dynamic_peak_deg": 1e-5, "base_deflection_peak_deg": 1e-5}),
    Claim("upper-body-torso",
          "The same reach with the torso added to the compensating set (degree of redundancy 8, Eq. 30), its RNS "
          "input P_bc ddq_ca also holding the static load (the frozen-base CoM, StaticBalance): the base keeps its "
          "start equilibrium. Without that level (qp-no-balance) the raw peak is 29 % of none's, all static sag "
          "(docs/systems/S4-upper-body.md); the price is 0.73 rad of torso and 0.65 rad of left-arm motion.",
          "Sect. 4.3, Eq. 30; Fig. 7",
          _UB_TARGETS + (Target("base_deflection_peak_deg", "closed-form", "<=", of="none", factor=0.2),),
          _UB_PLOTS, _UB_BETTER, {"base_deflection_dynamic_peak_deg": 1e-5, "base_deflection_peak_deg": 1e-5}),
    Claim("endlink-osf",
          "RNS w.r.t. the end link (Eqs. 33-39) tracks a motion/force task on a surface with no spurious "
          "reconfiguration, where the operational-space formulation (Eqs. 31-36) reconfigures the arm.",
          "Sect. 5, Eqs. 31-39; Figs. 9, 10",
          (Target("path_error_rms_mm", "qp", "<=", 1.0, unit="mm"),
           Target("force_error_rms_N", "qp", "<=", 0.5, unit="N")),
          _EL_PLOTS, _EL_BETTER, {"a1_excursion_rad": 1e-4}, camera=(90.0, 0.0)),
    Claim("endlink-osf-near-singular",
          "The same task from a stretched arm (99.5 % of its reach): the end-link RNS stays on the path. On this "
          "path, which leaves the singular region, OSF's joint-speed peak equals the RNS one within 3 %; the "
          "paper's OSF peaks show when the path ends there (docs/systems/S5-endlink.md, tests/test_endlink_fig10.py).",
          "Sect. 5, Eqs. 33-39",
          (Target("path_error_rms_mm", "qp", "<=", 1.0, unit="mm", note="this report's target: endlink-osf's"),
           Target("force_error_rms_N", "qp", "<=", 0.5, unit="N", note="as endlink-osf")),
          _EL_PLOTS, _EL_BETTER, {"a1_excursion_rad": 1e-4}, camera=(90.0, 0.0)),
    Claim("endlink-osf-singular-end",
          "Near a kinematic singularity OSF reconfigures the arm (spurious link motion, higher joint speeds) where "
          "the end-link RNS does not: the near-singular semicircle run backward, the hand coming to rest with p4 at "
          "99.91 % of the reach. Both track the path and the force equally.",
          "Sect. 5, Eqs. 31-39; Fig. 10",
          (Target("path_error_rms_mm", "qp", "<=", 1.0, unit="mm", note="as endlink-osf"),
           Target("path_error_rms_mm", "osf", "<=", 1.0, unit="mm", note="equal tracking: as endlink-osf"),
           Target("force_error_rms_N", "qp", "<=", 0.5, unit="N", note="as endlink-osf"),
           Target("force_error_rms_N", "osf", "<=", 0.5, unit="N", note="equal force tracking"),
           Target("joint_speed_peak_rad_s", "osf", ">=", of="qp", factor=2.0, full_only=True,
                  note="this report's reading of Fig. 10 (tests/test_endlink_fig10.py: measured 3.4x)"),
           Target("joint_speed_after_path_rad_s", "osf", ">=", of="qp", factor=10.0, full_only=True,
                  note="self-motion once the hand has stopped, an order of magnitude (measured 880x)")),
          _EL_PLOTS, _EL_BETTER, {"a1_excursion_rad": 1e-4}, camera=(90.0, 0.0)),
    Claim("balance-sagittal",
          "Hip strategy by reactionless motion w.r.t. the foot moment (Eq. 41): a continuous push on the back "
          "is absorbed with the foot kept flat.", "Sect. 4, Eq. 41; Fig. 11",
          _BALANCE_TARGETS + (Target("recovered", "qp", "==", True, full_only=True),),
          _BALANCE_PLOTS, _BALANCE_BETTER, _BALANCE_FLOOR, camera=(90.0, -5.0)),
    Claim("balance-frontal",
          "Ankle strategy in the frontal plane (three links, two joints, Eq. 41) under a push on the shoulder.",
          "Sect. 4, Eq. 41; Fig. 12 a-c", _BALANCE_TARGETS, _BALANCE_PLOTS, _BALANCE_BETTER,
          _BALANCE_FLOOR, camera=(0.0, -5.0)),
    Claim("balance-frontal-liftleg",
          "Ankle strategy on both feet, then the lift-leg strategy on one foot when the push persists "
          "(HOAP-2's frontal joints: two ankle and two hip rolls; on both soles the legs sway in parallel, the "
          "paper's three-link two-joint model; the left foot lifted, its four-link three-joint model).",
          "Sect. 4, Eq. 41; Fig. 12 d-h",
          (Target("survived", "qp", "==", True), Target("foot_tilt_max_deg", "qp", "<=", 0.5, unit="deg"),
           Target("max_push_survived_N", "qp", ">=", of="none", factor=1.2, full_only=True,
                  note="on both soles (ankle strategy, the hold phase) beyond one sole's reach; lift-leg within it; "
                       "every push of the 0.375 N grid up to the bisection's bracket survives "
                       "(docs/systems/S6-balance.md)")),
          _BALANCE_PLOTS, _BALANCE_BETTER, _BALANCE_FLOOR, camera=(0.0, -5.0)),
    Claim("cleaning",
          "A small humanoid wipes a wall: the hand follows a 30 mm line down at 5 N with end-link RNS "
          "motion/force control (Eq. 37), the foot flat.", "Sect. 5, Eq. 37; Figs. 13, 14",
          _CLEAN_TARGETS, _CLEAN_PLOTS, _CLEAN_BETTER, {"path_error_rms_mm": 1e-3, "force_error_rms_N": 1e-3}),
    Claim("cleaning-balance",
          "The same wiping task with the RNS w.r.t. the hand used to keep the centre of pressure centred.",
          "Sect. 5, Eq. 37; Figs. 13, 14", _CLEAN_TARGETS, _CLEAN_PLOTS,
          {**_CLEAN_BETTER, "cop_x_abs_max_mm": "lower"}, {"path_error_rms_mm": 1e-3, "force_error_rms_N": 1e-3}),
    Claim("talos-balance",
          "A full humanoid (Talos, nv 38) keeps its balance under a push on the torso with the RNS w.r.t. the "
          "feet (Eq. 41) above a CoM lean, a hand task and posture; a stiff posture alone does not.",
          "Sect. 4, Eq. 41 (Figs. 11, 12 on a full humanoid)",
          (Target("survived", "qp", "==", True, note="at the scenario's nominal push"),
           Target("foot_tilt_max_deg", "qp", "<=", 0.5, unit="deg"),
           Target("relaxed_ticks", "qp", "<=", 0, note="no tick had to drop a limit"),
           Target("survived", "none", "==", False, note="the stiff posture falls at this push"),
           Target("max_push_survived_N", "qp", ">=", of="none", factor=1.0, full_only=True, note="qp > none")),
          (Plot("sole_tilt_deg", "sole tilt [deg]", reduce="abs", logy=True, title="sole tilt (fell: > 0.5 deg)"),
           Plot("cop_margin_m", "CoP margin [mm]", scale=1e3, title="CoP distance to the support's edge")),
          {"survived": "higher", "foot_tilt_max_deg": "lower", "cop_margin_min_m": "higher", "relaxed_ticks": "lower",
           "max_push_survived_N": "higher"}, {"foot_tilt_max_deg": 1e-3}, camera=(90.0, -10.0)),
    Claim("talos-standing",
          "Unpushed, the same stack stands still: no relaxed tick, the CoM does not drift, the soles stay flat.",
          "Sect. 4 (sanity case)",
          (Target("com_drift_max_m", "qp", "<=", 0.005, unit="m", note="the scenario's 'small (< 5 mm)'"),
           Target("relaxed_ticks", "qp", "<=", 0), Target("foot_tilt_max_deg", "qp", "<=", 0.5, unit="deg")),
          (Plot("sole_tilt_deg", "sole tilt [deg]", reduce="abs", title="sole tilt"),),
          {"com_drift_max_m": "lower", "relaxed_ticks": "lower", "foot_tilt_max_deg": "lower"},
          {"com_drift_max_m": 1e-4, "foot_tilt_max_deg": 1e-3}, camera=(90.0, -10.0)),
)}


# what each scenario's report shows beside its targets' metrics (metric -> note); the targets themselves are
# stated once, in CLAIMS
_BAL = {"cop_margin_min_m": "reported (> 0: CoP inside the support polygon)", "recovered": "reported"}
_EL = {"joint_speed_peak_rad_s": "reported (qp vs osf)", "joint_excursion_max_rad": "reported (qp vs osf)",
       "a1_excursion_rad": "reported: the shoulder's motion (the RNS controllers hold it: ker M_Am = e_a1)",
       "joint_speed_after_path_rad_s": "reported: self-motion left when the hand has stopped"}
_UB = {"base_static_sag_final_deg": "reported (equilibrium of the end posture)", "task_error_final_m": "reported",
       "torso_excursion_max_rad": "reported", "left_arm_excursion_max_rad": "reported"}
_TALOS = {"cop_margin_min_m": "reported (> 0)", "tick_us_median": "reported"}
REPORTED: dict[str, dict[str, str]] = {
    "balance-sagittal": _BAL, "balance-frontal": _BAL, "balance-frontal-liftleg": _BAL,
    "cleaning": {"foot_tilt_max_deg": "reported (foot flat)", "joint_speed_peak_rad_s": "reported",
                 "tau_peak_Nm": "reported (limit 9)"},
    "cleaning-balance": {"foot_tilt_max_deg": "reported", "cop_x_mm": "reported: vs cleaning (CoP centred)",
                         "joint_speed_peak_rad_s": "reported", "tau_peak_Nm": "reported (limit 9)"},
    "endlink-osf": _EL, "endlink-osf-near-singular": {"jacobian_sigma_min_m": "distance to the singularity", **_EL},
    "endlink-osf-singular-end": {"a1_excursion_rad": _EL["a1_excursion_rad"]},
    "flexible-base": {"damping_ratio_predicted": "Eq. 24 with the chosen G_b (dominant mode)",
                      "damping_ratio_measured": "the fit to MuJoCo's base motion"},
    "macro-mini": {"settling_time_s": "5% band (reported)", "mini_joint_speed_peak_rad_s": "reported",
                   "mini_torque_peak_Nm": "reported"},
    "space-arm7": {"ee_reach_max_m": "reported (19 mm; the path allows 21 mm)", "ee_travel_m": "reported"},
    "space-ets7": {"ee_travel_m": "reported"},
    "space-attitude": {"attitude_error_initial_deg": "1 deg", "attitude_settling_time_s": "reported (1% of initial)"},
    "talos-balance": _TALOS, "talos-standing": _TALOS, "upper-body": {**_UB, "degree_of_redundancy": "5"},
    "upper-body-torso": {**_UB, "degree_of_redundancy": "8"},
}


def shown(scenario: str, extra: dict | None = None) -> dict[str, str]:
    """The metrics a scenario's report shows, each with its note: its targets' (the target's text), the
    reported ones (:data:`REPORTED`), then ``extra`` (e.g. a Scenario's own ``targets``, for a scenario
    without a claim)."""
    c = CLAIMS.get(scenario)
    out: dict[str, str] = {}
    for t in (c.targets if c else ()):
        out[t.metric] = "; ".join(x for x in (out.get(t.metric), t.text()) if x)
    for k, v in (*REPORTED.get(scenario, {}).items(), *(extra or {}).items()):
        out.setdefault(k, v)  # a target's text is not overwritten by a note
    return out


def directions(scenario: str) -> dict[str, str]:
    """Metric -> "lower"/"higher" for the gate (the scenario's own and the common ones)."""
    c = CLAIMS.get(scenario)
    return {**COMMON_BETTER, **(c.better if c else {})}


def floors(scenario: str) -> dict[str, float]:
    """Metric -> absolute tolerance of the gate (round-off level), where declared."""
    c = CLAIMS.get(scenario)
    return {**COMMON_FLOOR, **(c.floor if c else {})}
