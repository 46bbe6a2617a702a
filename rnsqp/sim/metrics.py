"""Signal metrics over a run's log: base attitude, settling time, dominant period, decay amplitude.

Functions of logged samples only (no MuJoCo state): ``t`` in s, MuJoCo ``qpos`` rows (free-joint
quaternions w-first, world frame), scalar signals in their own units. The scenarios' metrics are built
from these; the loop's own counters are in :mod:`rnsqp.sim.tally`.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..system import System

__all__ = ["base_attitude_deg", "decay_amplitude", "dominant_period", "finite_max", "finite_min", "finite_or_none",
           "finite_rms", "free_body_motion", "path_length", "settling_time"]


def _free_joint_qadr(system: System, which: int | str) -> int:
    m = system.mj_model
    free = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    if not free:
        raise ValueError(f"robot {system.name!r} has no free joint")
    if isinstance(which, (int, np.integer)):
        if not 0 <= which < len(free):
            raise IndexError(f"robot {system.name!r} has {len(free)} free joint(s); index {which} is out of range")
        return int(m.jnt_qposadr[free[which]])
    for j in free:
        jname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
        bname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.jnt_bodyid[j])
        if which in (jname, bname):
            return int(m.jnt_qposadr[j])
    raise KeyError(f"robot {system.name!r}: no free joint or free body named {which!r}")


def base_attitude_deg(system: System, qpos_log: np.ndarray, body_or_free_joint_index: int | str = 0) -> np.ndarray:
    """Rotation angle [deg] of a free joint's orientation relative to its first sample, per row.

    ``qpos_log`` is MuJoCo qpos (rows = samples; world quaternions w-first). ``body_or_free_joint_index``:
    the index among the free joints (0 = the first) or the name of the free joint or of its body.
    The angle is that of ``R_0^T R_k``: ``2 atan2(|vec(q_0^* q_k)|, |w(q_0^* q_k)|)`` in [0, 180].
    """
    qpos_log = np.atleast_2d(np.asarray(qpos_log, dtype=float))
    a = _free_joint_qadr(system, body_or_free_joint_index)
    quat = qpos_log[:, a + 3 : a + 7]
    quat = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    w0, v0 = quat[0, 0], -quat[0, 1:]  # conjugate of the first sample
    w, v = quat[:, 0], quat[:, 1:]
    rw = w0 * w - v @ v0
    rv = w0 * v + w[:, None] * v0 + np.cross(v0, v)
    return np.degrees(2.0 * np.arctan2(np.linalg.norm(rv, axis=1), np.abs(rw)))


def free_body_motion(system: System, qpos_log: np.ndarray,
                     free_joint: int | str = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per row of MuJoCo qpos, a free body's (a foot's, a base's) motion as a sole sees it: the tilt of its z axis
    from the world vertical (roll and pitch only) [deg], its yaw about the vertical relative to the first row
    [deg], and the horizontal slip of its origin from the first row [m, world x-y]. ``free_joint``: as
    :func:`base_attitude_deg`."""
    a = _free_joint_qadr(system, free_joint)
    tilt, yaw = np.zeros(len(qpos_log)), np.zeros(len(qpos_log))
    R = np.zeros(9)
    for i, row in enumerate(qpos_log):
        mujoco.mju_quat2Mat(R, row[a + 3 : a + 7] / np.linalg.norm(row[a + 3 : a + 7]))
        tilt[i] = math.degrees(math.acos(min(1.0, R[8])))
        yaw[i] = math.degrees(math.atan2(R[3], R[0]))
    slip = np.linalg.norm(qpos_log[:, a : a + 2] - qpos_log[0, a : a + 2], axis=1)
    return tilt, yaw - yaw[0], slip


def path_length(x: np.ndarray) -> float:
    """Length [m] of a sampled path (rows: points [m]) over its finite rows; 0.0 with fewer than two."""
    x = np.asarray(x, float)
    x = x[np.all(np.isfinite(x), axis=1)]
    return float(np.sum(np.linalg.norm(np.diff(x, axis=0), axis=1))) if len(x) > 1 else 0.0


def settling_time(t: np.ndarray, signal: np.ndarray, band: float, final: float | None = None) -> float:
    """Last time [s] at which ``|signal - final| > band * |signal[0] - final|``.

    ``final`` defaults to the last sample. Returns 0.0 if the signal never leaves the band and ``t[-1]``
    if it is still outside at the end (not settled). Resolution: one sample (the time of the last
    sample outside the band is returned, so the true crossing lies within the next sample interval).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(signal, dtype=float)
    if t.shape != x.shape or t.ndim != 1 or t.size == 0:
        raise ValueError(f"settling_time: t and signal must be equal-length 1-D arrays, got {t.shape} and {x.shape}")
    final = x[-1] if final is None else float(final)
    limit = band * abs(x[0] - final)
    outside = np.flatnonzero(np.abs(x - final) > limit)
    if outside.size == 0:
        return 0.0
    return float(t[outside[-1]])


def dominant_period(t: np.ndarray, signal: np.ndarray) -> float:
    """Period [s] of the largest non-DC peak of the (mean-removed, Hann-windowed, 8x zero-padded) spectrum."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(signal, dtype=float)
    if t.size < 4:
        raise ValueError("dominant_period needs at least 4 samples")
    dt = float(np.median(np.diff(t)))
    grid = np.arange(t[0], t[-1] + 0.5 * dt, dt)
    y = np.interp(grid, t, x)  # uniform grid (a no-op for a uniformly sampled log)
    y = (y - y.mean()) * np.hanning(y.size)
    nfft = 8 * int(2 ** math.ceil(math.log2(y.size)))
    spec = np.abs(np.fft.rfft(y, nfft))
    freqs = np.fft.rfftfreq(nfft, dt)
    spec[freqs < 1.0 / (t[-1] - t[0] + dt)] = 0.0  # ignore DC and sub-record drift
    i = int(np.argmax(spec))
    if spec[i] == 0.0:
        raise ValueError("dominant_period: the signal has no oscillation")
    return float(1.0 / freqs[i])


def decay_amplitude(t: np.ndarray, signal: np.ndarray, t_at: float, period: float | None = None) -> float:
    """Oscillation amplitude near ``t_at``: the peak ``|signal|`` in a window of one period centred at ``t_at``.

    Method: the dominant period T comes from :func:`dominant_period` (largest peak of the mean-removed,
    Hann-windowed, zero-padded FFT of the whole record) unless ``period`` is given; the window
    ``[t_at - T/2, t_at + T/2]`` is clipped to the record. A period-wide window always holds one positive
    and one negative half-wave crest, so for ``A e^{-σt} sin(ωt)`` the result lies between
    ``A e^{-σ(t_at + T/2)}`` and ``A e^{-σ(t_at - T/2)}``. Subtract any offset (equilibrium) first.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(signal, dtype=float)
    T = dominant_period(t, x) if period is None else float(period)
    sel = (t >= t_at - 0.5 * T) & (t <= t_at + 0.5 * T)
    if not np.any(sel):
        raise ValueError(f"decay_amplitude: no sample within one period ({T:g} s) of t = {t_at:g} s")
    return float(np.max(np.abs(x[sel])))


def finite_or_none(x: float) -> float | None:
    """``x`` as a float, or None if it is not finite (a running extreme never measured, e.g. still inf)."""
    return float(x) if math.isfinite(x) else None


def finite_rms(x) -> float | None:
    """RMS of the finite entries (None: none finite); finite_min, finite_max likewise."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x**2))) if x.size else None


def finite_min(x) -> float | None:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.min(x)) if x.size else None


def finite_max(x) -> float | None:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.max(x)) if x.size else None
