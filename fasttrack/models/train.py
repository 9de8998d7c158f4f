"""CD-M learning of the CRBM and the imCRBM (paper §3.1, §4.1, Appendix steps 1–9).

One iteration for a window (h, x⁺), with k the active component (notation of
:mod:`fasttrack.models.kernels`)::

    1. k⁺ ~ p(q | x⁺, h) at τ            (labelled: k⁺ = the window's label; K = 1: k⁺ = 0)
    2. z⁺ ~ p_{k⁺}(z | x⁺, h)             (sampled)
    3. positive statistics with p_{k⁺}(z | x⁺, h)
    4. x⁻ = E_k[x | z, h]                 (mean field, paper footnote 2; k = the component of z)
    5. k⁻ ~ p(q | x⁻, h) at τ
    6. z⁻ ~ p_{k⁻}(z | x⁻, h)
    7. steps 4–6 M − 1 more times (CD-M); the last z⁻ is not needed
    8. negative statistics with p_{k⁻}(z | x⁻, h)
    9. update the parameters of k⁺ and k⁻

Statistics (summed over the mini-batch, each window adding its positive terms to k⁺ and
subtracting its negative ones from k⁻; p are hidden probabilities, r = x − ĉ_k for
``gradient: exact`` or x for ``gradient: code``)::

    ΔW_k ∝ Σ x pᵀ    ΔB_k ∝ Σ h pᵀ    ΔDh_k ∝ Σ p    ΔC_k ∝ Σ r    ΔA_k ∝ Σ h rᵀ

and the update, with batch size n, rate ε (ε_A for A), momentum μ and decay λ on W, A, B::

    Δθ ← μ Δθ + ε (g/n − λ θ);   θ ← θ + Δθ

Mini-batches are windows in a fresh random order every epoch. The CD chain (steps 1–8) runs in
one of two implementations with identical random numbers (counter-based, one key per window):
``fused`` — a parallel Numba kernel over blocks of windows (:func:`fasttrack.models.cd._cd_fused`; every component's
hidden inputs of a block in one pass over the concatenated weights, see
:mod:`fasttrack.models.kernels`); ``blas`` — per Gibbs step one OpenBLAS GEMM for the hidden inputs
of the whole mini-batch and every component, (B, D) @ (D, K·H), then a serial Numba pass over the
windows with the fused kernel's helpers (``cd._cd_blas``, ``cd._gibbs_rows``; no parallel region).
The two differ only in the rounding of the hidden inputs (the GEMM's blocking and FMA): they take the
same decisions unless a uniform falls within rounding of its probability and then agree to ~1e-15,
not bit for bit, so the faster one is not picked per shape behind the default. On one
thread ``blas`` is 1.1–1.2× faster (D = 40, H = 100, batch 100, CPU time); ``fused`` also uses the
other cores. The statistics are then summed by GEMMs grouped per component (``cd.gradients``).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ..errors import InputError, RunError
from ..motion import windows
# draw_keys and train_step are also read as ``train.draw_keys`` / ``train.train_step`` by fasttrack.bench.models
from .cd import KERNELS, draw_keys, train_step  # noqa: F401
from .io import load_checkpoint, save_checkpoint, save_model
from .model import MotionModel
from .params import TrainState, init_params
from .settings import ModelSettings


# ----------------------------------------------------------------------------------------------
# the training loop
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class TrainProgress:
    """Passed to ``progress`` after every epoch; ``str()`` is the one-line display."""
    epoch: int
    epochs: int
    recon: float
    seconds: float
    eta: float
    cases_per_s: float

    def __str__(self):
        return (f"epoch {self.epoch}/{self.epochs}  recon {self.recon:.4g}  "
                f"{self.cases_per_s:,.0f} cases/s  elapsed {_hms(self.seconds)}  left {_hms(self.eta)}")


def _hms(s: float) -> str:
    s = int(round(max(s, 0.0)))
    return f"{s // 3600:d}:{s // 60 % 60:02d}:{s % 60:02d}"


class DivergenceError(RunError):
    """Training diverged; ``epoch`` is the first bad epoch and ``last_good`` the state before it."""

    def __init__(self, message: str, epoch: int, last_good: TrainState):
        super().__init__(message)
        self.epoch = epoch
        self.last_good = last_good


def resolve_labels(settings: ModelSettings, labels, label_names, n: int):
    """(labels (n,) int64 with −1 = sample the positive component, component names (K,))."""
    K = settings.components
    names = None
    if labels is not None:
        labels = np.asarray(labels)
        if labels.shape != (n,):
            raise InputError(f"training labels: expected one label per window ({n}), got shape {labels.shape}")
        if labels.dtype.kind in "OUS":
            names = tuple(label_names) if label_names is not None else tuple(dict.fromkeys(labels.tolist()))
            lookup = {v: i for i, v in enumerate(names)}
            missing = sorted(set(labels.tolist()) - set(lookup))
            if missing:
                raise InputError(f"training labels {missing} are not among the label names {list(names)}")
            labels = np.array([lookup[v] for v in labels.tolist()], dtype=np.int64)
        else:
            labels = labels.astype(np.int64)
            names = tuple(label_names) if label_names is not None else tuple(
                f"label{i}" for i in range(int(labels.max()) + 1 if n else 0))
    if not settings.labelled:
        return np.full(n, -1, dtype=np.int64), tuple(f"q{k}" for k in range(K))
    if labels is None:
        raise InputError("model.labelled is true but the training windows have no activity labels; "
                         "label the takes (data.train[].label) or set model.labelled: false")
    if len(names) > K:
        raise InputError(f"model.labelled: {len(names)} activity labels ({', '.join(names)}) need at least "
                         f"{len(names)} components; set model.components >= {len(names)}")
    if n and (labels.min() < 0 or labels.max() >= K):
        raise InputError(f"training labels must lie in 0..{K - 1}, got {labels.min()}..{labels.max()}")
    return labels, tuple(names) + tuple(f"q{k}" for k in range(len(names), K))


def _check_data(X, H, order: int):
    X = np.ascontiguousarray(X, dtype=np.float64)
    H = np.ascontiguousarray(H, dtype=np.float64)
    if X.ndim != 2 or X.shape[0] == 0:
        raise InputError(f"training data: expected windows X of shape (n >= 1, D), got {X.shape}")
    n, D = X.shape
    if H.shape != (n, order * D):
        raise InputError(f"training data: history must have shape ({n}, order*D = {order * D}) for model.order "
                         f"{order}, got {H.shape}")
    for name, arr in (("X", X), ("H", H)):
        bad = np.flatnonzero(~np.isfinite(arr).all(axis=1))
        if bad.size:
            raise InputError(f"training data: window {int(bad[0])} of {name} holds NaN or inf; clean the takes")
    return X, H


def train(settings: ModelSettings, X, H, labels=None, rng: Optional[np.random.Generator] = None,
          progress: Optional[Callable] = None, *, label_names=None, normalizer=None, state: TrainState = None,
          checkpoint: Optional[Callable] = None, config_text: str = ""):
    """Train a CRBM (K = 1) or imCRBM on windows X (n,D), H (n,N·D) by CD-M; returns a MotionModel.

    ``labels`` (n,) activity labels (ints or strings; used when ``settings.labelled``), ``rng`` the
    generator of everything random (seeded from ``settings.seed`` when None), ``progress(info)``
    is called after every epoch with a :class:`TrainProgress`, ``checkpoint(model, state)`` every
    ``settings.checkpoint_every`` epochs and, with the last good state, before a
    :class:`DivergenceError` is raised or a KeyboardInterrupt is passed on. ``state`` continues an interrupted run (its generator state included).
    """
    s = settings
    if s.kernel not in KERNELS:
        raise InputError(f"model.kernel: {s.kernel!r}; choose one of {', '.join(KERNELS)}")
    X, H = _check_data(X, H, s.order)
    n, D = X.shape
    lab, names = resolve_labels(s, labels, label_names, n)
    if rng is None:
        rng = np.random.default_rng(s.seed)

    if state is None:
        p0 = init_params(s.components, D, s.hidden, s.order, rng, s.init_scale, s.bias_init_scale)
        state = TrainState(p0, p0.zeros_like(), 0, [], rng.bit_generator.state, 0.0)
    else:
        P = state.params
        if (P.K, P.D, P.H, P.order) != (s.components, D, s.hidden, s.order):
            raise InputError(f"resume: the checkpoint has K={P.K}, D={P.D}, H={P.H}, order {P.order} but the "
                             f"settings and data ask for K={s.components}, D={D}, H={s.hidden}, order {s.order}; "
                             f"start afresh without --resume")
        state = state.copy()
        if state.rng_state is not None:
            rng.bit_generator.state = state.rng_state

    def make_model(st: TrainState):
        return MotionModel(st.params.copy(), settings=s, normalizer=normalizer, labels=names,
                           config_text=config_text, recon=np.array(st.recon, dtype=np.float64))

    params, velocity = state.params, state.velocity
    last_good = state.copy()
    first = state.recon[0] if state.recon else None
    t_start = time.perf_counter() - state.seconds
    done_before = state.epoch
    for epoch in range(state.epoch, s.epochs):
        t0 = time.perf_counter()
        perm = rng.permutation(n)
        mom = 0.0 if epoch < s.warmup_epochs else s.momentum
        total = 0.0
        try:
            for b0 in range(0, n, s.batch):
                idx = perm[b0:b0 + s.batch]
                total += train_step(params, velocity, X[idx], H[idx], lab[idx], rng, s, mom)
                if not math.isfinite(total):
                    break
        except KeyboardInterrupt:           # keep what the completed epochs learned
            if checkpoint is not None:
                checkpoint(make_model(last_good), last_good)
            raise
        recon = total / n
        bad = not math.isfinite(recon) or not params.is_finite()
        if not bad and first is not None and recon > s.divergence * first:
            bad = True
        if bad:
            why = "is not finite" if not math.isfinite(recon) or not params.is_finite() else \
                f"{recon:.3g} exceeds {s.divergence:g} × the first epoch's {first:.3g}"
            if checkpoint is not None:
                checkpoint(make_model(last_good), last_good)
            raise DivergenceError(
                f"training diverged at epoch {epoch + 1}: the reconstruction error {why}; lower model.lr "
                f"(now {s.lr:g}) or model.lr_A (now {s.lr_A:g}); the last good parameters are those of epoch "
                f"{last_good.epoch}" + (" (saved to the checkpoint)" if checkpoint is not None else ""),
                epoch + 1, last_good)
        if first is None:
            first = recon
        state.recon.append(recon)
        state.epoch = epoch + 1
        state.rng_state = rng.bit_generator.state
        state.seconds = time.perf_counter() - t_start
        last_good = state.copy()
        if progress is not None:
            dt = time.perf_counter() - t0
            rate = state.seconds / max(state.epoch - done_before, 1)
            progress(TrainProgress(state.epoch, s.epochs, recon, state.seconds, rate * (s.epochs - state.epoch),
                                   n / max(dt, 1e-12)))
        if checkpoint is not None and s.checkpoint_every and state.epoch % s.checkpoint_every == 0 \
                and state.epoch < s.epochs:
            checkpoint(make_model(state), state)
    return make_model(state)


# ----------------------------------------------------------------------------------------------
# training from a config (``fasttrack train`` and the experiment runner)
# ----------------------------------------------------------------------------------------------

def training_data(data, settings: ModelSettings):
    """(X, H, labels, label_names, normalizer) of ``data.train`` (a ``data:`` section) via fasttrack.motion.windows."""
    return windows.training_set(data, settings.order)


def throttle(fn: Callable, every_s: float = 2.0) -> Callable:
    """``fn(str(info))`` at most every ``every_s`` seconds, and always for the first and last epoch."""
    last = [-math.inf]

    def call(info):
        now = time.perf_counter()
        final = getattr(info, "epoch", 0) == getattr(info, "epochs", -1) or getattr(info, "epoch", 0) == 1
        if final or now - last[0] >= every_s:
            last[0] = now
            fn(str(info))
    return call


def checkpoint_path(model_path) -> Path:
    """``checkpoint.h5`` beside ``model.h5`` (``<stem>.checkpoint.h5`` beside any other name)."""
    p = Path(model_path)
    return p.with_name(p.stem + ".checkpoint.h5") if p.name != "model.h5" else p.with_name("checkpoint.h5")


def train_from_data(settings: ModelSettings, data, path, seed: int = 0, config_text: str = "",
                    progress: Optional[Callable] = None, resume: bool = False,
                    rng: Optional[np.random.Generator] = None):
    """Train on ``data.train`` (a ``data:`` section) with ``settings`` and write the model to ``path``
    (atomically), keeping ``config_text`` (the config it was trained for: fasttrack.config.model_config_text).

    The generator is seeded with ``settings.seed``, else ``seed`` (the config's). Checkpoints go to
    ``checkpoint.h5`` beside ``model.h5`` (``<stem>.checkpoint.h5`` for other names); ``resume``
    continues from it. ``progress`` receives display strings (throttled). Returns the model.
    """
    X, H, labels, names, norm = training_data(data, settings)
    ck = checkpoint_path(path)
    state = None
    if resume:
        if not ck.is_file():
            raise InputError(f"{ck}: no checkpoint to resume from; run without --resume")
        _, state = load_checkpoint(ck)
    if rng is None:
        rng = np.random.default_rng(seed if settings.seed is None else settings.seed)
    text = config_text
    try:
        model = train(settings, X, H, labels, rng, throttle(progress) if progress else None, label_names=names,
                      normalizer=norm, state=state, config_text=text,
                      checkpoint=lambda m, st: save_checkpoint(ck, m, st))
    except DivergenceError as e:
        raise DivergenceError(f"{e}: {ck} (continue from it with --resume after lowering the rates)",
                              e.epoch, e.last_good) from None
    save_model(model, path)
    return model
