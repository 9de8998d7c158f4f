"""The trained motion model: parameters, settings, normaliser and labels in one object.

A :class:`MotionModel` is what ``fasttrack train`` writes (``model.h5``, see
:mod:`fasttrack.models.io`) and what the tracker and ``fasttrack generate`` read. It works in
the model's space — z-scored invariant frames x (D,), histories h (N·D,) newest first — and
carries the :class:`~fasttrack.motion.representation.Normalizer` (μ, σ) that maps it to poses.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from . import energy
from .kernels import concat_weights
from .params import Params
from .predict import generate, predict
from .settings import ModelSettings


class MotionModel:
    """K CRBM components (K = 1: the CRBM) of order N over D visible and H hidden units.

    ``labels[k]`` names component k (the activity label of a labelled model, ``q<k>`` otherwise);
    ``normalizer`` is None only for models trained on bare arrays; ``recon`` the per-epoch
    reconstruction error of training; ``config_text`` the resolved config it was trained with.
    """

    def __init__(self, params: Params, settings: Optional[ModelSettings] = None, normalizer=None,
                 labels=None, config_text: str = "", recon=None, versions: Optional[dict] = None):
        self.params = params
        self.settings = settings if settings is not None else ModelSettings(
            components=params.K, hidden=params.H, order=params.order)
        self.normalizer = normalizer
        self.labels = tuple(labels) if labels else tuple(f"q{k}" for k in range(params.K))
        if len(self.labels) != params.K:
            raise ValueError(f"MotionModel: {len(self.labels)} labels for {params.K} components")
        self.config_text = config_text
        self.recon = np.zeros(0) if recon is None else np.asarray(recon, dtype=np.float64)
        self.versions = dict(versions or {})
        self._kernel_weights = {}

    # -- sizes ---------------------------------------------------------------------------------
    @property
    def order(self) -> int:
        return self.params.order

    @property
    def components(self) -> int:
        return self.params.K

    @property
    def hidden(self) -> int:
        return self.params.H

    @property
    def dim(self) -> int:
        return self.params.D

    def kernel_weights(self, precision: str = "float64") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(W (K,D,H), W_kᵀ (K,H,D), W_cat (D,K·H)) in ``precision``, cached (a trained model's parameters
        do not change); W_cat[i, k·H + j] = W[k, i, j] (:func:`fasttrack.models.kernels.concat_weights`)."""
        if precision not in self._kernel_weights:
            W = self.params.W.astype(np.float32 if precision == "float32" else np.float64)
            self._kernel_weights[precision] = (W, np.ascontiguousarray(W.transpose(0, 2, 1)), concat_weights(W))
        return self._kernel_weights[precision]

    def __repr__(self):
        kind = "CRBM" if self.components == 1 else f"imCRBM-{self.components}"
        return f"MotionModel({kind}, D={self.dim}, H={self.hidden}, order={self.order}, labels={self.labels})"

    # -- inference -----------------------------------------------------------------------------
    def predict(self, hist_z, G: Optional[int] = None, tau: Optional[float] = None, rng=None):
        """x_z (P,D), comp (P,): one sample of p(x|h) per history row (see fasttrack.models.predict)."""
        rng = np.random.default_rng() if rng is None else rng
        return predict(self, hist_z, self.settings.gibbs_steps if G is None else G,
                       self.settings.tau_test if tau is None else tau, rng)

    def generate(self, seed_hist_z, T: int, G: Optional[int] = None, tau: Optional[float] = None, rng=None):
        """Roll out T frames from a seed history (see :func:`fasttrack.models.predict.generate`)."""
        rng = np.random.default_rng() if rng is None else rng
        return generate(self, seed_hist_z, T, self.settings.gibbs_steps if G is None else G,
                        self.settings.tau_test if tau is None else tau, rng)

    def free_energy(self, x_z, hist_z) -> np.ndarray:
        """F_k(x|h) (P,K)."""
        return energy.free_energy(self.params, x_z, hist_z)

    def component_posterior(self, x_z, hist_z, tau: Optional[float] = None) -> np.ndarray:
        """p(q=k | x, h) (P,K) at ``tau`` (default: the test-time temperature)."""
        return energy.component_posterior(self.params, x_z, hist_z, self.settings.tau_test if tau is None else tau)

    # -- files ---------------------------------------------------------------------------------
    def save(self, path) -> None:
        # cycle: io builds MotionModel
        from .io import save_model
        save_model(self, path)

    @classmethod
    def load(cls, path) -> "MotionModel":
        # cycle: io builds MotionModel
        from .io import load_model
        return load_model(path)
