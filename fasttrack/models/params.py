"""Parameters of an implicit mixture of K CRBMs (K = 1: the CRBM), their initialisation and the
state of a training run over them (:class:`TrainState`, what a checkpoint holds).

Shapes (paper Eq. 6–8; the slice ``[k]`` is the k-th component CRBM, N the order, D the visible
and H the hidden dimension)::

    W  (K, D, H)     visible–hidden weights        W_ijk
    A  (K, N·D, D)   autoregressive weights        ĉ_k = C_k + h A_k
    B  (K, N·D, H)   history–hidden weights        d̂_k = Dh_k + h B_k
    C  (K, D)        static visible biases
    Dh (K, H)        static hidden biases (the paper's D; renamed to keep D for the dimension)

The history h (N·D,) lists the past frames newest first: ``h[n·D:(n+1)·D] = x_{t−1−n}``.
"""
from __future__ import annotations

import contextlib
import ctypes
import glob
import json
import os
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

#: parameter names in a fixed order (io, updates)
NAMES = ("W", "A", "B", "C", "Dh")
#: the weights that weight decay applies to (Taylor's code: W, A, B; never the biases)
DECAYED = ("W", "A", "B")


@dataclass
class Params:
    """The five parameter arrays (float64, C-contiguous); shapes are checked against each other."""
    W: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    Dh: np.ndarray

    def __post_init__(self):
        for n in NAMES:
            setattr(self, n, np.ascontiguousarray(getattr(self, n), dtype=np.float64))
        if self.W.ndim != 3:
            raise ValueError(f"Params: W must be (K, D, H), got shape {self.W.shape}")
        K, D, H = self.W.shape
        if self.A.ndim != 3 or self.A.shape[0] != K or self.A.shape[2] != D or self.A.shape[1] % D or not self.A.shape[1]:
            raise ValueError(f"Params: A must be (K={K}, N*D, D={D}), got {self.A.shape}")
        ND = self.A.shape[1]
        want = {"B": (K, ND, H), "C": (K, D), "Dh": (K, H)}
        for n, shape in want.items():
            if getattr(self, n).shape != shape:
                raise ValueError(f"Params: {n} must have shape {shape}, got {getattr(self, n).shape}")

    # -- sizes ---------------------------------------------------------------------------------
    @property
    def K(self) -> int:
        return self.W.shape[0]

    @property
    def D(self) -> int:
        return self.W.shape[1]

    @property
    def H(self) -> int:
        return self.W.shape[2]

    @property
    def order(self) -> int:
        return self.A.shape[1] // self.D

    # -- helpers -------------------------------------------------------------------------------
    def arrays(self) -> dict:
        return {n: getattr(self, n) for n in NAMES}

    def copy(self) -> "Params":
        return Params(**{n: a.copy() for n, a in self.arrays().items()})

    def zeros_like(self) -> "Params":
        return Params(**{n: np.zeros_like(a) for n, a in self.arrays().items()})

    def is_finite(self) -> bool:
        return all(bool(np.all(np.isfinite(a))) for a in self.arrays().values())

    def Wt(self) -> np.ndarray:
        """W_kᵀ as (K, H, D), C-contiguous (the layout of the visible update)."""
        return np.ascontiguousarray(self.W.transpose(0, 2, 1))

    def history_terms(self, hist) -> tuple[np.ndarray, np.ndarray]:
        """ĉ (P,K,D) = C + h A_k and d̂ (P,K,H) = Dh + h B_k for histories (P, N·D), by one GEMM each."""
        K, D, H = self.W.shape
        ND = self.A.shape[1]
        h = np.ascontiguousarray(hist, dtype=np.float64).reshape(-1, ND)
        A2 = self.A.transpose(1, 0, 2).reshape(ND, K * D)    # [n, k·D + i] = A[k, n, i]
        B2 = self.B.transpose(1, 0, 2).reshape(ND, K * H)
        chat = (h @ A2).reshape(-1, K, D) + self.C[None]
        dhat = (h @ B2).reshape(-1, K, H) + self.Dh[None]
        return np.ascontiguousarray(chat), np.ascontiguousarray(dhat)


@dataclass
class TrainState:
    """Everything needed to continue a run exactly: parameters, momentum, epoch, generator state."""
    params: Params
    velocity: Params
    epoch: int = 0                                  # epochs completed
    recon: list = field(default_factory=list)      # mean ‖x⁺ − x⁻‖² per window, per epoch
    rng_state: Optional[dict] = None               # numpy bit generator state after `epoch` epochs
    seconds: float = 0.0

    def copy(self) -> "TrainState":
        return TrainState(self.params.copy(), self.velocity.copy(), self.epoch, list(self.recon),
                          None if self.rng_state is None else json.loads(json.dumps(self.rng_state)),
                          self.seconds)


def init_params(components: int, dim: int, hidden: int, order: int, rng: np.random.Generator,
                scale: float = 0.01, bias_scale: float = 0.0) -> Params:
    """W, A, B ~ N(0, scale²) independently per component; C, Dh ~ N(0, bias_scale²) (default 0: the
    paper; Taylor's code: scale 0.01 and bias_scale 0.01). The bias draws come after W, A, B, so
    bias_scale = 0 leaves the weights (and the generator's later numbers) exactly as before.

    The components differ only through their random weights; the learning temperature τ keeps the
    early, almost equal free energies from handing every case to one component (paper Appendix).
    """
    K, D, H, N = int(components), int(dim), int(hidden), int(order)
    W = scale * rng.standard_normal((K, D, H))
    A = scale * rng.standard_normal((K, N * D, D))
    B = scale * rng.standard_normal((K, N * D, H))
    if bias_scale > 0:
        C = bias_scale * rng.standard_normal((K, D))
        Dh = bias_scale * rng.standard_normal((K, H))
    else:
        C, Dh = np.zeros((K, D)), np.zeros((K, H))
    return Params(W=W, A=A, B=B, C=C, Dh=Dh)


# ----------------------------------------------------------------------------------------------
# BLAS threads
# ----------------------------------------------------------------------------------------------

#: (get, set) of the OpenBLAS bundled with NumPy, found once; (None, None) if there is none
_OPENBLAS = None
#: symbol names of OpenBLAS's thread-count functions (NumPy's scipy-openblas64 build, then plain OpenBLAS)
_OPENBLAS_SYMBOLS = (("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
                     ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
                     ("openblas_get_num_threads", "openblas_set_num_threads"))


def _openblas():
    global _OPENBLAS
    if _OPENBLAS is None:
        _OPENBLAS = (None, None)
        libs = os.path.join(os.path.dirname(np.__file__), os.pardir, "numpy.libs")
        for path in sorted(glob.glob(os.path.join(libs, "*openblas*"))):
            try:
                lib = ctypes.CDLL(path)          # already loaded by NumPy: the same instance
            except OSError:
                continue
            for get, set_ in _OPENBLAS_SYMBOLS:
                if hasattr(lib, get) and hasattr(lib, set_):
                    g, s = getattr(lib, get), getattr(lib, set_)
                    g.restype, g.argtypes = ctypes.c_int, []
                    s.restype, s.argtypes = None, [ctypes.c_int]
                    _OPENBLAS = (g, s)
                    return _OPENBLAS
    return _OPENBLAS


@contextlib.contextmanager
def single_blas_thread():
    """Run NumPy's GEMMs on one OpenBLAS thread inside the block (restored after).

    The model's GEMMs are small (≤ 1000 × 240 × 1400) and sit next to Numba parallel regions:
    threaded, OpenBLAS's workers spin for a while after each call and, on 2 cores, starve the
    Numba workers (K = 1, N = 6 training ran 5–10× slower). A no-op without a bundled OpenBLAS.
    """
    get, set_ = _openblas()
    if get is None:
        yield
        return
    n = get()
    if n <= 1:
        yield
        return
    set_(1)
    try:
        yield
    finally:
        set_(n)
