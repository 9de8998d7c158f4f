"""Validity that tells: which frames of a take are valid and, for the others, which DoF leave their limits.

A frame is valid when :func:`fasttrack.body.kinematics.validity` accepts its pose (every DoF inside
``[DOF_LOWER, DOF_UPPER]`` and no gross limb interpenetration). :func:`limit_report` counts, per
DoF, the frames outside the limits and the largest excess; :func:`invalid_warning` is the one
line ``run`` / ``train`` print for a mostly invalid take, naming the options (``invalid: clamp``,
``widen`` or ``drop`` on the entry, :func:`fasttrack.motion.retarget.apply_invalid`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..body.kinematics import validity
from ..body.model import DOF, DOF_LOWER, DOF_UPPER, N_DOF, BodyShape


#: a take with a smaller share of valid frames is "mostly invalid" (run / train warn)
MOSTLY_INVALID = 0.5


@dataclass(frozen=True)
class LimitReport:
    """Which frames are valid and, per DoF, how often and how far the poses leave the limits (radians)."""
    valid: np.ndarray          # (F,) bool: fasttrack.body.kinematics.validity (limits and collisions)
    out_frames: np.ndarray     # (40,) frames outside each DoF's limits
    worst: np.ndarray          # (40,) largest excess over the limit (rad; 0 inside)
    lowest: np.ndarray         # (40,) smallest value
    highest: np.ndarray        # (40,) largest value

    @property
    def share(self) -> float:
        return float(np.mean(self.valid)) if self.valid.size else 0.0

    def describe(self, top: int = 3) -> str:
        """``"r_wrist_y leaves [-100, 100] deg in 80 % of frames by up to 35 deg; ..."`` (``""`` when all valid)."""
        F = max(self.valid.size, 1)
        parts = []
        for k in np.argsort(-self.worst, kind="stable")[:top]:
            if self.out_frames[k] == 0:
                break
            parts.append(f"{DOF[k].name} leaves [{np.degrees(DOF_LOWER[k]):.0f}, {np.degrees(DOF_UPPER[k]):.0f}] deg "
                         f"in {self.out_frames[k] / F:.0%} of frames by up to {np.degrees(self.worst[k]):.0f} deg")
        n_col = int(np.sum(~self.valid)) - int(np.sum(np.any(self._out_mask, axis=1))) if self._out_mask is not None else 0
        if n_col > 0:
            parts.append(f"{n_col} frames with interpenetrating limbs")
        return "; ".join(parts)

    _out_mask: np.ndarray | None = None


def limit_report(poses: np.ndarray, body: BodyShape) -> LimitReport:
    """The :class:`LimitReport` of retargeted poses (F,40)."""
    x = np.asarray(poses, dtype=np.float64)
    lo, hi = DOF_LOWER, DOF_UPPER
    exc = np.maximum(lo - x, 0.0) + np.maximum(x - hi, 0.0)
    exc[~np.isfinite(x)] = np.inf
    out = exc > 0
    return LimitReport(valid=validity(x, body) if x.shape[0] else np.zeros(0, dtype=bool), out_frames=out.sum(axis=0),
                       worst=exc.max(axis=0) if x.shape[0] else np.zeros(N_DOF),
                       lowest=x.min(axis=0) if x.shape[0] else np.zeros(N_DOF),
                       highest=x.max(axis=0) if x.shape[0] else np.zeros(N_DOF), _out_mask=out)


def invalid_warning(poses, body: BodyShape, where: str) -> str:
    """One line for a mostly invalid take (share of valid frames below :data:`MOSTLY_INVALID`), else ``""``."""
    rep = limit_report(poses, body)
    if rep.share >= MOSTLY_INVALID:
        return ""
    return (f"warning: {where}: only {rep.share:.0%} of frames are valid ({rep.describe(top=2) or 'limb collisions'}); "
            f"set invalid: clamp, widen or drop on the entry")
