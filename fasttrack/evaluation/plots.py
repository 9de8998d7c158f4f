"""Figures of an experiment (PNG, matplotlib's Agg renderer, no pyplot state).

* :func:`plot_frame_errors` — frame error e_t (mm) against frame number, the mean over
  runs of each method with a ±1 std band (paper Fig. 3a); segment boundaries dashed.
* :func:`plot_component_posterior` — the imCRBM component posterior π_{t,k} (T, K) over
  frames as a stacked area or a heat map (paper Fig. 3b).
* :func:`plot_per_camera` — monocular tracking: one panel per camera, methods as above
  (paper §6.3, Fig. 4).

Every file is written through fasttrack.io.atomic_path.
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from ..io import atomic_path
from .metrics import MethodErrors

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def _new_figure(**kw) -> "Figure":
    """A matplotlib Figure (imported on first use: matplotlib takes ~0.7 s to import, which every
    command that imports this module would otherwise pay before its first frame)."""
    from matplotlib.figure import Figure
    return Figure(**kw)

DPI = 100
BAND_ALPHA = 0.25


def _save(fig: Figure, path) -> Path:
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format=path.suffix.lstrip(".") or "png")
    return path


def _frame_panel(ax, methods: Sequence[MethodErrors], segments=(), frame_offset: int = 0) -> None:
    for m in methods:
        e = m.frame                                             # (R, T)
        with np.errstate(invalid="ignore"):
            mu = np.nanmean(e, axis=0) if np.any(np.isfinite(e)) else np.full(e.shape[1], np.nan)
            sd = np.nanstd(e, axis=0) if m.runs > 1 else np.zeros(e.shape[1])
        t = frame_offset + np.arange(e.shape[1])
        (line,) = ax.plot(t, mu, lw=1.2, label=f"{m.method} ({m.runs} run{'s' if m.runs > 1 else ''})")
        ax.fill_between(t, mu - sd, mu + sd, color=line.get_color(), alpha=BAND_ALPHA, lw=0)
    for label, start, stop in segments:
        ax.axvline(frame_offset + start, color="0.4", ls="--", lw=0.8)
        ax.text(frame_offset + start, 1.0, f" {label}", transform=ax.get_xaxis_transform(), va="top",
                fontsize=8, color="0.3")
    ax.set_xlabel("frame")
    ax.set_ylabel("mean marker error (mm)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")


def plot_frame_errors(path, methods: Sequence[MethodErrors], segments=(), title: str | None = None,
                      frame_offset: int = 0) -> Path:
    """Frame error per method: mean over runs, ±1 std band; ``segments`` (label, start, stop) marked."""
    fig = _new_figure(figsize=(9, 4))
    ax = fig.add_subplot()
    _frame_panel(ax, methods, segments, frame_offset)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return _save(fig, path)


def plot_component_posterior(path, posterior, labels: Sequence[str] | None = None, title: str | None = None,
                             kind: str = "area", frame_offset: int = 0) -> Path:
    """π_{t,k} (T, K) (rows normalised here) as a stacked area (``kind="area"``) or heat map ("heat")."""
    pi = np.asarray(posterior, dtype=np.float64)
    if pi.ndim != 2 or pi.shape[0] < 1 or pi.shape[1] < 1:
        raise ValueError(f"component posterior must be (T, K), got {pi.shape}")
    s = pi.sum(axis=1, keepdims=True)
    pi = np.divide(pi, s, out=np.zeros_like(pi), where=s > 0)
    T, K = pi.shape
    labels = list(labels) if labels is not None else [f"component {k}" for k in range(K)]
    if len(labels) != K:
        raise ValueError(f"{len(labels)} labels for {K} components")
    t = frame_offset + np.arange(T)
    fig = _new_figure(figsize=(9, 2.2 + 0.12 * K if kind == "heat" else 3))
    ax = fig.add_subplot()
    if kind == "area":
        ax.stackplot(t, pi.T, labels=labels)
        ax.set_ylim(0, 1)
        ax.set_ylabel("posterior")
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    elif kind == "heat":
        im = ax.imshow(pi.T, aspect="auto", origin="lower", interpolation="nearest", cmap="Greys",
                       vmin=0, vmax=1, extent=(t[0] - 0.5, t[-1] + 0.5, -0.5, K - 0.5))
        ax.set_yticks(range(K))
        ax.set_yticklabels(labels, fontsize=8)
        fig.colorbar(im, ax=ax, label="posterior")
    else:
        raise ValueError(f"kind must be 'area' or 'heat', got {kind!r}")
    ax.set_xlabel("frame")
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return _save(fig, path)


def plot_per_camera(path, per_camera: Mapping[str, Sequence[MethodErrors]], title: str | None = None,
                    frame_offset: int = 0) -> Path:
    """One panel per camera (monocular runs), each with every method's mean ± 1 std frame error."""
    if not per_camera:
        raise ValueError("plot_per_camera needs at least one camera")
    n = len(per_camera)
    fig = _new_figure(figsize=(9, 2.6 * n))
    axes = [fig.add_subplot(n, 1, i + 1) for i in range(n)]
    for ax, (cam, methods) in zip(axes, per_camera.items()):
        _frame_panel(ax, methods, (), frame_offset)
        ax.set_title(f"camera {cam}", fontsize=10)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path)
