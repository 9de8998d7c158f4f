"""Importance weights of a particle system, held as log-weights.

Notation: P particles with log-weights ``lw`` (P,) (any additive constant;
``-inf`` means zero weight). The value object :class:`Weights` computes once

    W_p = exp(lw_p - m) / Σ_q exp(lw_q - m),   m = max_q lw_q      (normalised weights)
    ESS = 1 / Σ_p W_p²                                               (effective sample size, in [1, P])
    log_mean = log( (1/P) Σ_p exp(lw_p) ) = m + log Σ_p exp(lw_p - m) - log P

``log_mean`` of the incremental weights is the SIR estimate of
log p(y_t | y_{1:t-1}) (the per-frame marginal likelihood).

Corner cases (never an exception, so a lost track does not stop a run):

* NaN log-weights count as ``-inf`` (a likelihood that failed on a particle
  gives that particle no weight), as in Chopin's ``particles``;
* ``+inf`` entries share the weight uniformly among themselves;
* all entries ``-inf`` (every particle invalid): ``W`` falls back to uniform,
  ``degenerate`` is True, ``ESS`` is reported as 0 and ``log_mean`` as -inf,
  so per-frame logs show the collapse instead of a healthy-looking P.
"""
from __future__ import annotations

import numpy as np


class Weights:
    """Immutable log-weights ``lw`` (P,) with normalised ``W``, ``ESS``, ``log_mean``, ``degenerate``."""

    __slots__ = ("lw", "W", "ESS", "log_mean", "degenerate")

    def __init__(self, lw):
        lw = np.array(lw, dtype=np.float64, copy=True).reshape(-1)
        if lw.size == 0:
            raise ValueError("Weights needs at least one log-weight")
        lw[np.isnan(lw)] = -np.inf
        lw.setflags(write=False)
        P = lw.size
        m = lw.max()
        if m == np.inf:                      # +inf entries share the mass
            W = (lw == np.inf).astype(np.float64)
            W /= W.sum()
            log_mean, degenerate = np.inf, False
        elif m == -np.inf:                   # nothing has support: uniform fallback, flagged
            W = np.full(P, 1.0 / P)
            log_mean, degenerate = -np.inf, True
        else:
            e = np.exp(lw - m)               # exp(-inf) = 0 for zero-weight particles
            s = e.sum()                      # >= 1 (the max contributes exp(0))
            W = e / s
            log_mean, degenerate = float(m + np.log(s) - np.log(P)), False
        W.setflags(write=False)
        object.__setattr__(self, "lw", lw)
        object.__setattr__(self, "W", W)
        object.__setattr__(self, "ESS", 0.0 if degenerate else float(1.0 / np.dot(W, W)))
        object.__setattr__(self, "log_mean", log_mean)
        object.__setattr__(self, "degenerate", degenerate)

    def __setattr__(self, name, value):
        raise AttributeError("Weights is immutable")

    def __reduce__(self):                    # pickle (process pools) by the log-weights alone
        return (Weights, (np.array(self.lw),))

    @classmethod
    def uniform(cls, P: int) -> "Weights":
        """lw = 0 for P particles (W = 1/P, ESS = P)."""
        return cls(np.zeros(int(P)))

    @property
    def P(self) -> int:
        return int(self.lw.size)

    def add(self, delta) -> "Weights":
        """Weights(lw + delta) — multiply the weights by exp(delta); NaN/-inf in delta give zero weight."""
        delta = np.asarray(delta, dtype=np.float64).reshape(-1)
        if delta.size != self.lw.size:
            raise ValueError(f"Weights.add: {delta.size} increments for {self.lw.size} particles")
        with np.errstate(invalid="ignore"):   # -inf + +inf -> nan -> -inf
            return Weights(self.lw + delta)

    def __repr__(self) -> str:
        return f"Weights(P={self.P}, ESS={self.ESS:.1f}, degenerate={self.degenerate})"
