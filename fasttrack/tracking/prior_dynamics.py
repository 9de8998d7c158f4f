"""Learned-prior dynamics: a CRBM / imCRBM of order N as the transition density (paper §5).

Augmented state (paper §5, after Isard & Blake): every particle carries

* ``poses``  (P, 40)    x_t, the current global pose (what the likelihood scores);
* ``past``   (P, N, 40) x_{t−1}, …, x_{t−N}, the global poses before it (newest first);
* ``component`` (P,)    the mixture component drawn for x_t (0 for a CRBM).

All three are resampled together, so histories follow their particles. The
history the model conditions on is re-encoded from the global poses at every
step — v_{t−k} = invariant(x_{t−k} | x_{t−k−1}), z = (v − μ)/σ, k = 0..N−1 —
so the annealed filter's ``diffuse`` may move ``poses`` alone and the history
stays consistent with the poses actually kept.

One step::

    h = [z_t, z_{t−1}, …, z_{t−N+1}]           (P, N·D), k = 0 newest
    z_{t+1}, q ~ G alternating Gibbs steps      (fasttrack.models predict kernel)
    x_{t+1} = decode(z_{t+1}·σ + μ | x_t) + ε,  ε ~ N(0, diag σ_d²)   (footnote 3)

Fallback share (an option beyond the paper, off by default): with ``fallback_share`` s > 0 every
particle is, independently with probability s, moved by the Baseline's diffusion instead of the
prior, x_{t+1} = x_t + ε_b, ε_b ~ N(0, diag σ_b²) (its component is kept). The proposal is then the
mixture (1 − s)·p_prior + s·p_baseline, so particles survive where the motion leaves every
component of the prior (a broad fallback; docs/RESULTS.md measures it). The draws for it come after
the prior's, so s = 0 draws nothing and leaves the prior's numbers as they were.

Tempered share (an option beyond the paper, off by default; for mixtures): with ``tempered_share``
r > 0 every particle is, independently with probability r, predicted at the temperature
``tempered_tau`` τ_r instead of τ_test — its component redrawn from p(q=k | x, h) ∝ exp(−F_k/τ_r) —
and the rest at τ_test. The proposal is (1 − r)·p_τ + r·p_τr: most particles keep the sharp
prediction of τ_test = 1 while a few explore the other components, where free-energy margins of
hundreds of nats leave the τ = 1 posterior one-hot (docs/RESULTS.md, the imCRBM study). The draw
deciding which particles are tempered comes first, then the two groups' predictions in that order;
r = 0 draws nothing.

Start-up: the tracker is initialised from the first ground-truth frames (paper
§6 "Initialization": two frames give one velocity). While fewer than N past
poses are known, the step uses the *lower-order* model given (grown with a
first-order CRBM, as the paper does); the missing oldest past poses are filled
by repeating the oldest known one, which only the lower-order model would read.
"""
from __future__ import annotations

from typing import Callable, Mapping

import numpy as np

from ..motion.representation import step_from_invariant, step_to_invariant
from .dynamics import gaussian_diffusion, initial_poses

PredictFn = Callable[[np.ndarray, np.random.Generator], tuple[np.ndarray, np.ndarray]]


class PriorDynamics:
    """Transition x̂_t → x̂_{t+1} through a learned motion model (see the module docstring).

    ``model`` is a fasttrack.models MotionModel; ``lower`` an optional lower-order model used
    while the history is short; ``std`` the (40,) diffusion σ added to the decoded pose;
    ``gibbs_steps`` G and ``tau`` the test-time temperature of the prediction kernel;
    ``fallback_share`` s and ``fallback_std`` σ_b (40,) the Baseline share of the proposal;
    ``tempered_share`` r and ``tempered_tau`` τ_r the share predicted at τ_r (mixtures only).
    """

    def __init__(self, model, std, gibbs_steps: int = 100, tau: float = 1.0, lower=None,
                 fallback_share: float = 0.0, fallback_std=None, tempered_share: float = 0.0,
                 tempered_tau: float = 100.0):
        if not 0.0 <= float(fallback_share) <= 1.0:
            raise ValueError(f"fallback_share must lie in [0, 1], got {fallback_share}")
        if not 0.0 <= float(tempered_share) <= 1.0:
            raise ValueError(f"tempered_share must lie in [0, 1], got {tempered_share}")
        if not float(tempered_tau) > 0:
            raise ValueError(f"tempered_tau must be > 0, got {tempered_tau}")
        self.tempered_share = float(tempered_share)
        self.tempered_tau = float(tempered_tau)
        if fallback_share > 0 and fallback_std is None:
            raise ValueError("fallback_share > 0 needs fallback_std (the Baseline's diffusion σ)")
        self.fallback_share = float(fallback_share)
        self.fallback_std = None if fallback_std is None else np.asarray(fallback_std, dtype=np.float64)
        self.model = model
        self.lower = lower
        self.order = int(model.order)
        self.std = np.asarray(std, dtype=np.float64)
        self.G = int(gibbs_steps)
        self.tau = float(tau)
        self.components = int(model.components)

    # -- history encoding -------------------------------------------------------------------
    def history(self, model, poses: np.ndarray, past: np.ndarray) -> np.ndarray:
        """h (P, N_m·D) for ``model`` (order N_m ≤ N): z of the steps x_{t−k−1} → x_{t−k}, k = 0 newest."""
        N = int(model.order)
        chain = np.concatenate([poses[:, None, :], past[:, :N, :]], axis=1)   # x_t, x_{t-1}, ..., x_{t-N}
        inv = step_to_invariant(chain[:, :-1], chain[:, 1:])                  # (P, N, D), k = 0 newest
        z = model.normalizer.encode(inv)
        return np.ascontiguousarray(z.reshape(poses.shape[0], -1))

    # -- the Dynamics protocol ----------------------------------------------------------------
    def init(self, poses0, P: int, rng) -> dict:
        """Every particle starts at the last initial pose with the known poses before it as history."""
        x0 = initial_poses(poses0, self.std.shape[0])
        known = x0[::-1]                                      # newest first
        past = np.empty((self.order, x0.shape[1]))
        for k in range(self.order):
            past[k] = known[min(k + 1, known.shape[0] - 1)]
        return {"poses": np.repeat(known[:1], P, axis=0),
                "past": np.repeat(past[None], P, axis=0),
                "known": np.full(P, x0.shape[0] - 1, dtype=np.int64),
                "component": np.zeros(P, dtype=np.int64)}

    def propagate(self, state: Mapping[str, np.ndarray], rng) -> dict:
        poses, past, known = state["poses"], state["past"], state["known"]
        model = self.model
        if self.lower is not None and int(known.min()) < self.order:
            model = self.lower
        h = self.history(model, poses, past)
        z, comp = self.predict(model, h, rng)
        v = model.normalizer.decode(z)
        new = step_from_invariant(v, poses)
        new = gaussian_diffusion(new, self.std, rng)
        new_past = np.concatenate([poses[:, None, :], past[:, :-1, :]], axis=1)
        comp = np.asarray(comp, dtype=np.int64) if model is self.model else np.zeros(len(new), np.int64)
        if self.fallback_share > 0:
            pick = np.flatnonzero(rng.random(len(new)) < self.fallback_share)
            if pick.size:
                new[pick] = gaussian_diffusion(poses[pick], self.fallback_std, rng)
                comp[pick] = np.asarray(state["component"], dtype=np.int64)[pick]
        return {"poses": new, "past": new_past, "known": known + 1, "component": comp}

    def predict(self, model, h: np.ndarray, rng) -> tuple[np.ndarray, np.ndarray]:
        """z (P, D), components (P,): at τ_test, or with the tempered share at τ_r (module docstring)."""
        if self.tempered_share <= 0 or int(model.components) < 2:
            return model.predict(h, self.G, self.tau, rng)
        hot = rng.random(len(h)) < self.tempered_share
        z = comp = None
        for rows, tau in ((np.flatnonzero(~hot), self.tau), (np.flatnonzero(hot), self.tempered_tau)):
            if rows.size == 0:
                continue
            zr, cr = model.predict(np.ascontiguousarray(h[rows]), self.G, tau, rng)
            if z is None:
                z = np.empty((len(h),) + zr.shape[1:], dtype=zr.dtype)
                comp = np.empty(len(h), dtype=np.asarray(cr).dtype)
            z[rows], comp[rows] = zr, cr
        return z, comp

    def diffuse(self, state: Mapping[str, np.ndarray], scale: float, rng) -> dict:
        out = dict(state)
        out["poses"] = gaussian_diffusion(state["poses"], self.std, rng, scale)
        return out
