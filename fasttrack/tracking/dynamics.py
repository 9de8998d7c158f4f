"""Dynamics: the transition density p(x̂_t | x̂_{t-1}) a particle filter samples from.

A *particle state* is a plain ``dict[str, numpy.ndarray]`` of per-particle
arrays, each of shape (P, ...). The filter (fasttrack.tracking.filters) knows
only two things about it: every array has leading dimension P and is resampled
together (``state[k][A]`` for every key k), and ``state["poses"]`` (P, D) is
the current global pose x_t the likelihood scores (D = 40, the DOF layout of
fasttrack.body.model, in a real tracker; any D in tests). Everything else is
owned by the dynamics that created it — histories for an order-N prior, global
position and heading, mixture components, ids — and travels with its particle.

The protocol (structural; no base class needed)::

    init(poses0, P, rng)          -> state     # poses0 (T0, D) global poses, oldest first (or (D,))
    propagate(state, rng)         -> state     # x_t ~ p(x_t | x̂_{t-1}); new dict, inputs untouched
    diffuse(state, scale, rng)    -> state     # jitter x_t by scale·σ (annealing layers)

``diffuse`` is needed by the annealed filter only. A dynamics whose other
arrays depend on the current pose should keep them as functions of past poses
(e.g. store the global poses x_{t-N..t-1} and encode the invariant history at
the next ``propagate``), so that ``diffuse`` may move ``poses`` alone.

The paper's Baseline (§6, "Baseline"): zero-order dynamics
x_t = x_{t-1} + ε, ε ~ N(0, diag σ²), :class:`BaselineDynamics`.
:func:`gaussian_diffusion` is the same jitter, for the small noise after a
learned prior's sample (paper footnote 3).
"""
from __future__ import annotations

from typing import Mapping, Protocol, runtime_checkable

import numpy as np

State = dict   # dict[str, np.ndarray], every array (P, ...); "poses" (P, D) the current global pose


@runtime_checkable
class Dynamics(Protocol):
    """What a filter needs from a motion model (see the module docstring)."""

    def init(self, poses0: np.ndarray, P: int, rng: np.random.Generator) -> State: ...

    def propagate(self, state: State, rng: np.random.Generator) -> State: ...

    def diffuse(self, state: State, scale: float, rng: np.random.Generator) -> State: ...


def initial_poses(poses0, D: int | None = None) -> np.ndarray:
    """poses0 as a float64 (T0, D) array, oldest first; a single pose (D,) becomes (1, D)."""
    x = np.asarray(poses0, dtype=np.float64)
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2 or x.shape[0] < 1:
        raise ValueError(f"initial poses must be (T0, D) or (D,), got shape {np.shape(poses0)}")
    if D is not None and x.shape[1] != D:
        raise ValueError(f"initial poses have {x.shape[1]} DoF, the dynamics expects {D}")
    if not np.all(np.isfinite(x)):
        raise ValueError("initial poses contain NaN or inf")
    return np.ascontiguousarray(x)


def gaussian_diffusion(poses, std, rng, scale: float = 1.0) -> np.ndarray:
    """x + scale · σ ⊙ ε, ε ~ N(0, I) of shape (P, D); a new array (the input is not modified).

    One draw ``rng.standard_normal(x.shape)``, scaled and shifted in place (no temporaries).
    """
    x = np.asarray(poses, dtype=np.float64)
    eps = rng.standard_normal(x.shape)
    eps *= scale * np.asarray(std, dtype=np.float64)
    eps += x
    return eps


class BaselineDynamics:
    """Zero-order dynamics x_t = x_{t-1} + ε, ε ~ N(0, diag σ²) (the paper's Baseline).

    ``std`` is σ (D,) — e.g. ``TrackerSettings.diffusion.std()`` (mm for the root
    position, rad for angles) — or a scalar for every DoF. ``init_std`` (default 0)
    spreads the initial particles around the last initial pose; the paper starts
    every particle at the ground-truth pose. The state holds ``poses`` only.
    """

    def __init__(self, std, init_std=0.0):
        self.std = np.ascontiguousarray(np.atleast_1d(np.asarray(std, dtype=np.float64)))
        self.init_std = np.atleast_1d(np.asarray(init_std, dtype=np.float64))
        if self.std.ndim != 1 or np.any(self.std < 0) or not np.all(np.isfinite(self.std)):
            raise ValueError("BaselineDynamics: std must be a finite, non-negative scalar or (D,) vector")

    def init(self, poses0, P: int, rng) -> State:
        x0 = initial_poses(poses0)[-1]
        poses = np.tile(x0, (int(P), 1))
        if np.any(self.init_std > 0):
            poses = gaussian_diffusion(poses, self.init_std, rng)
        return {"poses": poses}

    def propagate(self, state: Mapping[str, np.ndarray], rng) -> State:
        out = dict(state)
        out["poses"] = gaussian_diffusion(state["poses"], self.std, rng)
        return out

    def diffuse(self, state: Mapping[str, np.ndarray], scale: float, rng) -> State:
        out = dict(state)
        out["poses"] = gaussian_diffusion(state["poses"], self.std, rng, scale)
        return out
