"""Foot contacts and gait phase of a mocap clip (for phase-matched joins, :mod:`fasttrack.motion.join`).

Notation (per clip, frames t, fps f): ``p_s(t)`` the lowest of the ankle and toe points of foot
s ∈ {L, R} (mm, Z up; the family tables of :mod:`fasttrack.motion.families` name them),
``h_s(t) = p_s,z(t) − floor`` with ``floor`` the 5th percentile of both feet's heights, and
``v_s(t)`` the ground speed of that point (mm/s, central differences).

* contact: ``c_s(t) = h_s(t) < CONTACT_HEIGHT_MM and v_s(t) < CONTACT_SPEED_MM_S``, runs shorter
  than ``MIN_CONTACT_S`` dropped, gaps shorter than ``MIN_GAP_S`` closed;
* touch-downs: the first frame ``t_k`` of each contact run of either foot, in time order;
* phase (cycles): ``φ(t_0) = 0`` at a left touch-down, ``0.5`` at a right one, then
  ``φ(t_{k+1}) = φ(t_k) + ½`` when the foot alternates and ``+ 1`` when the same foot touches down
  again (a missed step); linear between touch-downs and extrapolated with the median period
  ``T = median((t_{k+1} − t_k)/(φ_{k+1} − φ_k))`` before the first and after the last. So
  ``φ mod 1 = 0`` is a left and ``½`` a right touch-down. A clip with fewer than two touch-downs
  (standing, a held pose) is *static*: it has no phase and no period.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .families import resolve_points
from .skeleton import Clip

#: a foot is in contact when its lowest point is below this height above the clip's floor ...
CONTACT_HEIGHT_MM = 60.0
#: ... and moves slower than this over the ground
CONTACT_SPEED_MM_S = 500.0
#: contact runs shorter than this are dropped, gaps shorter than this are closed (seconds)
MIN_CONTACT_S = 0.05
MIN_GAP_S = 0.05


@dataclass(frozen=True)
class Gait:
    """Contacts (F, 2) bool (left, right), touch-down frames and their phases, period (frames; nan if static)."""
    contacts: np.ndarray
    touchdowns: np.ndarray
    touchdown_phase: np.ndarray
    period: float
    heights: np.ndarray          # (F, 2) h_s(t), mm

    @property
    def static(self) -> bool:
        return self.touchdowns.size < 2

    def phase(self, t) -> np.ndarray:
        """φ(t) in cycles (module docstring); t may be fractional."""
        if self.static:
            raise ValueError("phase: a static clip has no gait phase")
        k, T = self._knots()
        return np.interp(np.asarray(t, dtype=np.float64), k[:, 0], k[:, 1])

    def time_at(self, phi) -> np.ndarray:
        """t(φ), the inverse of :meth:`phase` (φ increases strictly with t)."""
        k, T = self._knots()
        return np.interp(np.asarray(phi, dtype=np.float64), k[:, 1], k[:, 0])

    def _knots(self):
        td = self.touchdowns.astype(np.float64)
        ph = self.touchdown_phase
        T = float(self.period)
        far = 1e4 * T
        k = np.column_stack([np.concatenate([[td[0] - far], td, [td[-1] + far]]),
                             np.concatenate([[ph[0] - far / T], ph, [ph[-1] + far / T]])])
        return k, T


def _clean_runs(c: np.ndarray, min_len: int, min_gap: int) -> np.ndarray:
    """Close gaps shorter than ``min_gap`` frames, then drop runs shorter than ``min_len``."""
    c = c.copy()
    F = c.size

    def runs(x, value):
        out, t = [], 0
        while t < F:
            if x[t] == value:
                s = t
                while t < F and x[t] == value:
                    t += 1
                out.append((s, t))
            else:
                t += 1
        return out

    for s, e in runs(c, False):
        if s > 0 and e < F and e - s < min_gap:
            c[s:e] = True
    for s, e in runs(c, True):
        if e - s < min_len:
            c[s:e] = False
    return c


def foot_points(clip: Clip, feet=None) -> np.ndarray:
    """(F, 2, 3) lowest foot point per side (left, right): of the ankle and toe points, the lower one.

    ``feet``: explicit joint names ``((left joints...), (right joints...))`` (positions of those
    joints); default: the family's ``l_ankle, l_toe`` / ``r_ankle, r_toe`` points.
    """
    G, p = clip.global_transforms()
    if feet is None:
        P = resolve_points(clip.skeleton, ("l_ankle", "l_toe", "r_ankle", "r_toe"), clip.source)
        ends = clip.end_positions(G, p)
        pts = {k: (ends if e else p)[:, j] for k, (j, e) in P.items()}
        sides = [np.stack([pts["l_ankle"], pts["l_toe"]], 1), np.stack([pts["r_ankle"], pts["r_toe"]], 1)]
    else:
        sides = [np.stack([p[:, clip.skeleton.index(n)] for n in names], 1) for names in feet]
    out = np.empty((clip.n_frames, 2, 3))
    for s, pts in enumerate(sides):
        low = np.argmin(pts[:, :, 2], axis=1)
        out[:, s] = pts[np.arange(clip.n_frames), low]
    return out


def analyse(clip: Clip, feet=None) -> Gait:
    """Contacts, left touch-downs and period of ``clip`` (module docstring)."""
    if clip.n_frames < 3:
        raise InputError(f"{clip.source}: gait analysis needs at least 3 frames, got {clip.n_frames}")
    fp = foot_points(clip, feet)
    z = fp[..., 2]
    floor = np.percentile(z, 5.0)
    h = z - floor
    v = np.linalg.norm(np.gradient(fp[..., :2], axis=0), axis=-1) * clip.fps
    c = (h < CONTACT_HEIGHT_MM) & (v < CONTACT_SPEED_MM_S)
    min_len = max(int(round(MIN_CONTACT_S * clip.fps)), 1)
    min_gap = max(int(round(MIN_GAP_S * clip.fps)), 1)
    c = np.column_stack([_clean_runs(c[:, s], min_len, min_gap) for s in range(2)])
    ev = sorted((int(t) + 1, s) for s in range(2) for t in np.flatnonzero(c[1:, s] & ~c[:-1, s]))
    td = np.array([t for t, _ in ev], dtype=np.int64)
    ph = np.zeros(td.size)
    for k in range(td.size):
        if k == 0:
            ph[k] = 0.5 * ev[0][1]
        else:
            ph[k] = ph[k - 1] + (0.5 if ev[k][1] != ev[k - 1][1] else 1.0)
    period = float(np.median(np.diff(td) / np.diff(ph))) if td.size >= 2 else float("nan")
    return Gait(contacts=c, touchdowns=td, touchdown_phase=ph, period=period, heights=h)
