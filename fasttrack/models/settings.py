"""Settings of the ``model:`` section (owned by fasttrack.models): the CRBM / imCRBM and its CD-M learning.

Defaults follow the paper (§6 "Learning", Appendix): H = 100 hidden units, CD-10, 5000 epochs of
mini-batches of 100 permuted windows, learning rate 1e-3 for every parameter but the
autoregressive weights A (1e-5), momentum 0.9, learning temperature τ = 100, first order.

Taylor's released code adds things the paper does not mention; each is a setting here and
**off by default** (the defaults follow the paper, so that the paper's models are reproduced and
the additions can be measured against them), and ``recipe: taylor`` switches them all on at once
(:data:`RECIPES`; a key given explicitly beside ``recipe`` still wins):

* ``weight_decay`` — L2 decay on W, A and B (Taylor's code: 2e-4), never on the biases;
* ``warmup_epochs`` — epochs trained without momentum (Taylor's code: 5);
* ``history_noise`` — std of Gaussian noise added to the history of every training window
  (Taylor's code: 1, i.e. unit noise on the z-scored history);
* ``bias_init_scale`` — std of the initial biases C, Dh (Taylor's code: 0.01; the paper's 0);
* prediction as Taylor's ``genmix.m`` does it: ``start_noise`` (the chain starts at
  x_{t−1} + 0.01·ε), ``final_mean_field`` (one last visible mean with the hidden probabilities
  instead of a sample) and ``gibbs_steps: 30``.

``gradient``: the CD gradient of C and A. ``exact`` uses the residual x − ĉ_k of the component
the statistic is assigned to (the derivative of −E); ``code`` uses x, as Taylor's imCRBM code
does. They coincide for K = 1 (ĉ is the same in both phases) and differ when k⁺ ≠ k⁻.

``labelled``: fix the positive-phase component to each window's activity label (imCRBM-2L, the
negative phase still samples it); otherwise it is sampled in both phases (imCRBM-10U, the CRBM).

``tau_test`` is the temperature of prediction and generation (Taylor's code: 1); ``gibbs_steps``
the G alternations of a prediction (paper: 100). The tracker has its own ``tracker.gibbs_steps``
and ``tracker.tau``; these two are the defaults of ``fasttrack generate`` and ``MotionModel.predict``.

``component_draw``: ``step`` (default, the paper's and genmix's Gibbs sampler: k ~ p(q | x, h) at
every one of the G steps) or ``once`` (an option: k drawn at the first step, from the chain's start,
and held; the other G − 1 steps then need one component's hidden input instead of K, so an
imCRBM-10's prediction costs about a CRBM's; a different sampler, its tracking cost measured in
docs/SPEED.md). For K = 1 the two are the same.

``precision``: the dtype of the prediction kernel. ``float32`` (default) halves the memory traffic
of the visible–hidden products: 1.8–1.9× faster than ``float64`` with 2 threads, 1.4–1.7× on one
(``fasttrack bench models``); on the same random numbers its samples differ from float64 ones by
~1e-6 and only where a uniform falls within ~1e-6 of its probability (every decision equal for
all 1000 particles of the benchmark). ``float64`` matches the NumPy reference to rounding.
Training always runs in float64, and a trained prior does not depend on this setting (its
stamp holds it at float64: fasttrack.experiment.artefacts.PREDICTION_ONLY).

``kernel``: the implementation of the CD-M chain — ``fused`` (one parallel Numba kernel over the
cases of a mini-batch) or ``blas`` (NumPy GEMMs per Gibbs step over the mini-batch, on one core).
Both draw the same counter-based random numbers and agree to ~1e-14. ``fused`` is the default
and the one that uses every core; on one core ``blas`` is 1.1–1.2× faster (K = 1 … 10), so it is
the better choice beside other work or with the ``omp`` threading layer on a loaded machine,
where a parallel region per mini-batch can stall.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar, Literal, Optional

from ..schema import bounded

#: named presets of ``model.recipe``: the values a recipe gives the keys a config leaves unset.
#: ``paper`` is the dataclass defaults (CVPR 2010 §6 and Appendix); ``taylor`` is Taylor's released
#: imCRBM code (``mixgaussiancrbm*.m`` for learning, ``genmix.m`` for generation).
RECIPES = {
    "paper": {},
    "taylor": {
        "history_noise": 1.0,        # past(:, …) = batchdata(mb−hh, :) + randn(…)
        "weight_decay": 2e-4,        # wdecay on vishid, pastvis, pasthid (not the biases)
        "warmup_epochs": 5,          # momentum 0 for epochs 1-5, then 0.9
        "bias_init_scale": 0.01,     # visbiases, hidbiases = 0.01·randn
        "tau": 100.0,                # temp = 100 in the responsibilities during learning
        "tau_test": 1.0,             # samptemp = 1 in genmix
        "epochs": 5000,
        "gibbs_steps": 30,           # numGibbs = 30
        "start_noise": 0.01,         # visible(tt) = visible(tt−1) + 0.01·randn
        "final_mean_field": True,    # the last visible mean with hposteriors
    },
}


@dataclass(frozen=True)
class ModelSettings:
    #: a named preset of defaults (:data:`RECIPES`); keys given in the config override it
    recipe: Literal["paper", "taylor"] = "paper"
    components: int = bounded(1, ge=1, doc="K; 1 is the CRBM")
    hidden: int = bounded(100, ge=1, doc="H binary hidden units per component")
    order: int = bounded(1, ge=1, doc="N past frames in the history")
    labelled: bool = False
    # --- CD-M learning (paper §6 and Appendix) ---
    cd_steps: int = bounded(10, ge=1, doc="M of CD-M")
    epochs: int = bounded(5000, ge=1)
    batch: int = bounded(100, ge=1, doc="windows per mini-batch")
    lr: float = bounded(1e-3, gt=0, doc="learning rate of W, B, C, Dh")
    lr_A: float = bounded(1e-5, ge=0, doc="learning rate of the autoregressive weights A")
    momentum: float = bounded(0.9, ge=0, lt=1)
    tau: float = bounded(100.0, gt=0, doc="component temperature during learning")
    gradient: Literal["exact", "code"] = "exact"
    #: the divisor of a component's statistics: ``batch`` (the paper, Taylor's code: the mini-batch
    #: size) or ``own`` (its own share of the batch; a departure, fasttrack.models.train)
    component_norm: Literal["batch", "own"] = "batch"
    weight_decay: float = bounded(0.0, ge=0, doc="L2 decay on W, A, B (Taylor's code: 2e-4)")
    warmup_epochs: int = bounded(0, ge=0, doc="epochs without momentum (Taylor's code: 5)")
    history_noise: float = bounded(0.0, ge=0, doc="std of noise on the history (Taylor's code: 1)")
    init_scale: float = bounded(0.01, gt=0, doc="std of the initial W, A, B")
    bias_init_scale: float = bounded(0.0, ge=0, doc="std of the initial C, Dh (Taylor's code: 0.01)")
    kernel: Literal["fused", "blas"] = "fused"
    checkpoint_every: int = bounded(100, ge=0, doc="epochs between checkpoints (0: never)")
    divergence: float = bounded(1e3, gt=1, doc="stop if recon error > this × first epoch's")
    seed: Optional[int] = None
    # --- prediction / generation ---
    tau_test: float = bounded(1.0, gt=0, doc="component temperature at test time")
    gibbs_steps: int = bounded(100, ge=1, doc="G alternations per prediction")
    precision: Literal["float64", "float32"] = "float32"
    start_noise: float = bounded(0.0, ge=0, doc="std of the noise on x_{t-1} that starts the chain (genmix: 0.01)")
    final_mean_field: bool = False
    #: "step": the component drawn at every Gibbs step (genmix, the paper); "once": drawn at the first
    #: step and held for the other G − 1 (an option, fasttrack.models.predict: an imCRBM's steps then
    #: cost a CRBM's)
    component_draw: Literal["step", "once"] = "step"

    #: later additions, left out of artefact stamps at their defaults (fasttrack.experiment.artefacts)
    STAMP_OMIT_AT_DEFAULT: ClassVar[tuple[str, ...]] = ("recipe", "bias_init_scale", "start_noise",
                                                        "final_mean_field", "component_norm", "component_draw")

    @classmethod
    def apply_presets(cls, data: dict) -> dict:
        """The raw ``model:`` mapping with the keys its ``recipe`` sets filled in where not given."""
        recipe = data.get("recipe", "paper")
        preset = RECIPES.get(recipe) if isinstance(recipe, str) else None
        if not preset:
            return dict(data)              # unknown names are reported by the Literal check
        return {**preset, **data}

    @classmethod
    def from_recipe(cls, recipe: str = "paper", **overrides) -> "ModelSettings":
        """Settings of a named recipe with ``overrides`` (the Python twin of ``model.recipe``)."""
        if recipe not in RECIPES:
            raise ValueError(f"unknown recipe {recipe!r}; choose one of {', '.join(RECIPES)}")
        obj = cls(**cls.apply_presets({"recipe": recipe, **overrides}))
        object.__setattr__(obj, "_given", dict(overrides, recipe=recipe))
        return obj

    def given(self) -> dict:
        """The keys this object was given explicitly (from YAML or :meth:`from_recipe`); for an object
        built otherwise, the fields that differ from what its recipe alone would give. Merging a
        method's overrides into this mapping and resolving again keeps the recipe semantics."""
        if "_given" in self.__dict__:
            return dict(self.__dict__["_given"])
        base = dataclasses.asdict(type(self)(**type(self).apply_presets({"recipe": self.recipe})))
        out = {k: v for k, v in dataclasses.asdict(self).items() if base[k] != v}
        out["recipe"] = self.recipe
        return out
