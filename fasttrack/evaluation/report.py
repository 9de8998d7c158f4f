"""``report.md``: the tables of an experiment, in the form of the paper's Tables 1–4.

* Sequence error: one row per method, a column for all frames and one per
  activity segment ``(label, start, stop)`` (frames [start, stop), as in
  ``Sequence.segments``), each cell ``mean ± std`` over the R runs (mm).
* Per-marker error: one row per marker of the HumanEva set, one column per
  method (mean over runs and frames, mm).
* Lost tracks (when a rule is given): runs lost, median first lost frame.
* Optional figure links, free-text notes and the resolved config.
* A take without ground truth has no errors: pass no methods and the per-method
  :class:`TrackSummary` list instead; the report then says the errors were skipped and tables
  the runs, frames and effective sample sizes.

:func:`render_report` builds the text; :func:`write_report` writes it atomically.
"""
from __future__ import annotations

from pathlib import Path
from typing import NamedTuple, Sequence

import numpy as np

from ..body.model import MARKERS
from ..io import write_text
from .metrics import MethodErrors, mean_std


class HealthRow(NamedTuple):
    """Tracking health of one method over its runs (counts summed over runs)."""
    method: str
    runs: int
    frames: int                   # tracked frames per run
    low_ess: int                  # frames with ESS below ``ess_fraction`` · P
    degenerate: int               # frames where every weight was zero (log-weight −inf)
    no_foreground: int            # frames with no foreground pixel in any of the job's cameras
    stopped: int                  # runs stopped early because the person was lost


HEALTH_NOTE = ("Frames counted over all runs. Where every weight was zero the filter kept the predicted "
               "particles with uniform weights (the estimate is their mean) and resampled them.")


def health_lines(rows: Sequence[HealthRow], ess_fraction: float) -> list[str]:
    """The "Health" section: one row per method with any unhealthy frame (none: no section)."""
    bad = [r for r in rows if r.low_ess or r.degenerate or r.no_foreground or r.stopped]
    if not bad:
        return []
    table = _table(["Method", "Runs", "Frames per run", f"ESS < {ess_fraction:.0%} of P", "All weights zero",
                    "No foreground", "Runs stopped"],
                   [[r.method, str(r.runs), str(r.frames), str(r.low_ess), str(r.degenerate), str(r.no_foreground),
                     str(r.stopped)] for r in bad])
    return ["## Health", ""] + table + ["", HEALTH_NOTE, ""]


class LostRow(NamedTuple):
    """Lost and found without ground truth (tracker.lost) of one method over its runs."""
    method: str
    runs: int
    runs_lost: int                # runs with any lost frame
    lost_frames: int              # lost frames summed over runs
    reinit: int                   # re-initialisations summed over runs
    where: str                    # the lost frames of each lost run ("seed 0: 40-99; …")


LOST_NOTE = ("Lost without ground truth: {frames} consecutive frames where the estimated body covered less than "
             "{coverage:.0%} of the foreground or less than {overlap:.0%} of its silhouette lay on it, every "
             "weight was zero, or it faced against the person's clear direction of travel (tracker.lost; "
             "search.travel: 0 turns the last test off).")


def lost_lines(rows: Sequence[LostRow], frames: int, coverage: float, overlap: float) -> list[str]:
    """The "Lost and found" section: one row per method, when any run was lost (else no section)."""
    if not any(r.runs_lost or r.reinit or r.where for r in rows):
        return []
    table = _table(["Method", "Runs", "Runs lost", "Lost frames", "Re-initialised", "Where"],
                   [[r.method, str(r.runs), str(r.runs_lost), str(r.lost_frames), str(r.reinit), r.where or "–"]
                    for r in rows])
    return (["## Lost and found (no ground truth)", ""] + table
            + ["", LOST_NOTE.format(frames=frames, coverage=coverage, overlap=overlap), ""])


def start_lines(start: dict, picture: str | None = None) -> list[str]:
    """The "Start" section of ``init: search``: heading, height, the search's score, and its picture."""
    if not start or "heading" not in start:
        return body_lines(start)
    rows = [["Frame", str(int(start.get("frame", 0)))],
            ["Heading", f"{np.degrees(float(start['heading'])) % 360:.0f}° (chosen by {start['decided_by']})"],
            ["Body height", f"{float(start['height']):.0f} mm"],
            ["Log-likelihood of the start", f"{float(start['score']):.2f}"],
            ["Best facing the other way", f"{float(start['opposite']):.2f}"],
            ["Travel of the foreground", f"{float(start['travel']):.1f} mm/frame"]]
    if start.get("body_estimated"):
        rows[2] = ["Body height", f"{float(start['body_stature']):.0f} mm (estimated: below)"]
    out = ["## Start (automatic search)", ""] + _table(["", "Chosen"], rows) + [""]
    if picture:
        out += [f"![The start over each camera]({picture})", ""]
    return out + body_lines(start)


def body_lines(start: dict) -> list[str]:
    """The estimated body (``start_body_*`` of a job: fasttrack.experiment.body), or [] when it was not estimated."""
    if not start.get("body_estimated"):
        return []
    p = {k[len("body_param_"):]: float(v) for k, v in start.items() if k.startswith("body_param_")}
    L = {k[len("body_length_"):]: float(v) for k, v in start.items() if k.startswith("body_length_")}
    frames = ", ".join(str(int(t)) for t in np.atleast_1d(start.get("body_frames", [])))
    rows = [["Stature (top of the head, standing)", f"{float(start['body_stature']):.0f} mm"],
            ["Parameters", ", ".join(f"{k} {v:.4g}" for k, v in p.items())],
            ["Lengths (mm)", ", ".join(f"{k} {v:.0f}" for k, v in L.items())],
            ["Log-likelihood per frame (first body)",
             f"{float(start['body_score']):.2f} ({float(start['body_first_score']):.2f})"],
            ["Frames fitted", frames]]
    return (["### Body (estimated from the video: tracker.body.estimate)", ""] + _table(["", "Estimate"], rows)
            + [""])


class TrackSummary(NamedTuple):
    """What a take without ground truth can say of a method: runs, tracked frames, ESS (mean, std over runs, min)."""
    method: str
    runs: int
    frames: int
    ess_mean: float
    ess_std: float
    ess_min: float
    particles: int


#: the sentence of a report without ground truth
NO_TRUTH_NOTE = ("No ground truth for this take (no truth.h5): the marker errors, per-marker errors and lost "
                 "tracks are skipped. The estimates (results.h5: <job>/estimates, <job>/markers) and the "
                 "effective sample sizes (<job>/ess) are written.")


def _no_truth_lines(tracks: Sequence[TrackSummary], frame_offset: int) -> list[str]:
    o = int(frame_offset)
    T = max(t.frames for t in tracks)
    lines = [NO_TRUTH_NOTE, "", f"{T} tracked frames (video frames [{o}, {o + T})).", "", "## Tracks", ""]
    rows = [[t.method, str(t.runs), str(t.frames), _pm(t.ess_mean, t.ess_std), f"{t.ess_min:.1f}", str(t.particles)]
            for t in tracks]
    return lines + _table(["Method", "Runs", "Frames", "Mean ESS (± std over runs)", "Min ESS", "Particles"],
                          rows) + [""]


def _pm(mean: float, std: float) -> str:
    return "–" if not np.isfinite(mean) else f"{mean:.2f} ± {std:.2f}"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] + ["---:"] * (len(header) - 1)) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


def _check_segments(segments, T: int) -> list[tuple[str, int, int]]:
    out = []
    for seg in segments:
        label, start, stop = seg
        start, stop = int(start), int(stop)
        if not 0 <= start < stop:
            raise ValueError(f"segment {label!r}: need 0 <= start < stop, got [{start}, {stop})")
        out.append((str(label), start, min(stop, T)))
    return out


def render_report(methods: Sequence[MethodErrors], title: str = "Tracking results", segments=(),
                  lost_mm: float | None = None, lost_frames: int | None = None, notes: Sequence[str] = (),
                  figures: Sequence[tuple[str, str]] = (), config_text: str | None = None,
                  frame_offset: int = 0, tracks: Sequence[TrackSummary] = (), health: Sequence[str] = (),
                  start: Sequence[str] = ()) -> str:
    """The markdown text of the report (see the module docstring). ``figures`` are (caption, relative path).

    ``segments`` index the error arrays (0 = first tracked frame); column headings show them as
    video frame numbers, ``frame_offset`` + index (the plots' ``frame_offset``). With no
    ``methods`` (a take without ground truth) ``tracks`` must list the methods' summaries.
    ``health``: the lines of :func:`health_lines` and :func:`lost_lines` (placed before the figures);
    ``start``: those of :func:`start_lines` (after the title).
    """
    if not methods and not tracks:
        raise ValueError("render_report needs at least one method (or, without ground truth, its tracks)")
    if not methods:
        lines = [f"# {title}", ""] + list(start) + _no_truth_lines(tracks, frame_offset) + list(health)
        return "\n".join(lines + _tail(figures, notes, config_text))
    T = max(m.frames for m in methods)
    segs = _check_segments(segments, T)
    runs = sorted({m.runs for m in methods})
    lines = [f"# {title}", ""] + list(start)
    o = int(frame_offset)
    lines += [f"Mean 15-marker error (mm), mean ± std over {', '.join(map(str, runs))} run(s) per method; "
              f"{T} tracked frames (video frames [{o}, {o + T})).", ""]

    header = ["Method", f"All frames [{o}, {o + T})"] + [f"{lab} [{o + a}, {o + b})" for lab, a, b in segs]
    rows = []
    for m in methods:
        row = [m.method, _pm(*m.summary())]
        row += [_pm(*m.summary(a, b)) for _, a, b in segs]
        rows.append(row)
    lines += ["## Sequence error", ""] + _table(header, rows) + [""]

    lines += ["## Per-marker error (mm, mean over runs and frames)", ""]
    per = [m.per_marker() for m in methods]
    rows = [[name] + [f"{p[j]:.1f}" if np.isfinite(p[j]) else "–" for p in per] for j, name in enumerate(MARKERS)]
    lines += _table(["Marker"] + [m.method for m in methods], rows) + [""]

    if lost_mm is not None and lost_frames is not None:
        lines += [f"## Lost tracks (error > {lost_mm:g} mm for {int(lost_frames)} consecutive frames)", ""]
        rows = []
        for m in methods:                      # first lost frame as a video frame number; frames tracked as a count
            lost = m.lost(lost_mm, lost_frames)
            firsts = [f for f in lost if f is not None]
            med = f"{o + np.median(firsts):.0f}" if firsts else "–"
            tracked = mean_std([f if f is not None else m.frames for f in lost])
            rows.append([m.method, f"{len(firsts)} / {m.runs}", med, _pm(*tracked)])
        lines += _table(["Method", "Runs lost", "Median first lost frame", "Frames tracked"], rows) + [""]

    return "\n".join(lines + list(health) + _tail(figures, notes, config_text))


def _tail(figures, notes, config_text) -> list[str]:
    lines: list[str] = []
    if figures:
        lines += ["## Figures", ""]
        for caption, rel in figures:
            lines += [f"![{caption}]({rel})", ""]
    if notes:
        lines += ["## Notes", ""] + [f"- {n}" for n in notes] + [""]
    if config_text:
        lines += ["## Resolved config", "", "```yaml", config_text.rstrip("\n"), "```", ""]
    return lines


def write_report(path, methods: Sequence[MethodErrors], **kwargs) -> Path:
    """Write :func:`render_report` (same keyword arguments) to ``path`` atomically; returns the path."""
    path = Path(path)
    write_text(path, render_report(methods, **kwargs))
    return path
