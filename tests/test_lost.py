"""Lost and found without ground truth: the rule fires on a diverged track and not on a good one; re-start by search."""
import shutil

import h5py
import numpy as np
import pytest

from fasttrack.body.model import DOF_INDEX, ROOT_YAW, body_from_lengths, rest_pose
from fasttrack.config import load_config
from fasttrack.errors import InputError
from fasttrack.experiment.runner import run_all
from fasttrack.tracking.lost import (LostMonitor, TravelWindow, frame_ranges, monitor_settings, ranges_text,
                                     restart_rows)
from fasttrack.tracking.scoring import PoseLikelihood, pose_likelihood
from fasttrack.tracking.settings import DiffusionSettings, LostSettings
from fasttrack.vision.camera import look_at
from fasttrack.vision.naive import make_synthetic_observation
from fasttrack.vision.settings import LikelihoodSettings

from conftest import TINY

BODY = body_from_lengths(1750.0)
CAMS = [look_at(f"C{i}", p, (0, 0, 950), focal=700.0) for i, p in enumerate([(3000, 0, 1800), (0, 3500, 1800)])]


def _monitor(T, rule):
    lk = LikelihoodSettings()
    ms = monitor_settings(lk)
    return LostMonitor(T, lambda x, o: pose_likelihood(x, BODY, o, ms), rule, (lk.silhouette, lk.bidirectional,
                                                                             lk.edge), lk.sigma)


def test_monitor_signals_and_rule():
    x = rest_pose(BODY)
    obs = make_synthetic_observation(x, BODY, CAMS, scale=0.25)
    away = x.copy()
    away[0] += 2500.0                                          # the estimate 2.5 m beside the person
    half = x.copy()
    half[0] += 150.0                                           # 15 cm off: still on the person
    rule = LostSettings(frames=3)
    m = _monitor(8, rule)
    fired = [m.update(i, e, obs, False) for i, e in enumerate([x, half, away, away, away, away, x, away])]
    assert m.coverage[0] > 0.8 and m.overlap[0] > 0.8 and m.coverage[1] > 0.3 and m.overlap[1] > 0.3
    # 2.5 m off, in front of camera C0: it hides the person there (coverage 1) but lies beside them
    assert m.overlap[2] < 0.2 and m.loglik[0] > m.loglik[2]
    far = x.copy()
    far[0] += 20000.0                                          # out of every view
    m.update(7, far, obs, False)
    assert m.coverage[7] == 0.0 and m.overlap[7] == 0.0
    assert fired == [False, False, False, False, True, False, False, False]
    assert m.lost.tolist() == [False, False, True, True, True, True, False, False]
    assert m.off.tolist() == [False, False, True, True, True, True, False, True]
    d = _monitor(3, LostSettings(frames=2))                    # every weight zero is off even on the person
    assert [d.update(i, x, obs, True) for i in range(3)] == [False, True, False] and d.lost.all()
    assert ranges_text(frame_ranges(m.lost, 10)) == "12-15" and ranges_text(frame_ranges([1, 0, 1], 0)) == "0, 2"
    before = m.coverage.copy()
    assert m.on_person(x, obs) and not m.on_person(away, obs) and not m.on_person(far, obs)
    np.testing.assert_array_equal(m.coverage, before)           # on_person records nothing


def test_facing_against_the_travel_is_off():
    """A front/back flip keeps the body on the person (coverage and overlap high): the travel tells it."""
    T, v = 6, np.array([30.0, 0.0])
    walk = np.tile(rest_pose(BODY), (T, 1))
    walk[:, 0] = -100.0 + v[0] * np.arange(T)
    obs = make_synthetic_observation(walk, BODY, CAMS, scale=0.25)
    tw = TravelWindow(obs, 20, float(walk[0, 2]), 100.0)
    assert tw.velocity(3) is None and tw.velocity(4) is not None   # 90 mm so far: not decisive; 120 mm: decisive
    np.testing.assert_allclose(tw.velocity(5), v, atol=0.3 * v[0])
    still = TravelWindow(make_synthetic_observation(np.tile(walk[0], (T, 1)), BODY, CAMS, scale=0.25),
                         20, float(walk[0, 2]), 100.0)
    assert still.velocity(5) is None                           # standing: never decisive
    assert TravelWindow(obs, 20, float(walk[0, 2]), 0.0).velocity(5) is None   # search.travel 0: off
    # below the facing speed (lost.facing_speed in mm per frame): stepping about, not walking
    assert TravelWindow(obs, 20, float(walk[0, 2]), 100.0, min_speed=31.0).velocity(5) is None
    np.testing.assert_allclose(TravelWindow(obs, 20, float(walk[0, 2]), 100.0, min_speed=25.0).velocity(5), v,
                               atol=0.3 * v[0])
    m = _monitor(T, LostSettings(frames=2))
    flipped = walk.copy()
    flipped[:, ROOT_YAW] += np.pi
    fired = [m.update(i, flipped[i], obs[i], False, tw.velocity(i)) for i in range(T)]
    assert np.all(m.coverage > 0.8) and np.all(m.overlap > 0.8)
    assert np.isnan(m.facing[:4]).all() and np.allclose(m.facing[4:], -1.0, atol=0.1)
    assert m.off.tolist() == [False] * 4 + [True, True] and fired == [False] * 5 + [True]
    ok = _monitor(T, LostSettings(frames=2))
    assert not any(ok.update(i, walk[i], obs[i], False, tw.velocity(i)) for i in range(T)) and not ok.off.any()
    assert np.allclose(ok.facing[4:], 1.0, atol=0.1)


def test_the_coverage_fading_from_its_best_is_off():
    """Rule 4: a slow drift off the person (the jog Baselines lagging the runner, docs/RESULTS.md §6) keeps κ above
    the 0.3 floor for long; the mean κ over ``coverage_window`` frames below ``coverage_ratio`` × its best calls it."""
    x = rest_pose(BODY)
    obs = make_synthetic_observation(x, BODY, CAMS, scale=0.25)
    T = 30
    drift = np.tile(x, (T, 1))
    drift[:, 0] += np.linspace(0.0, 300.0, T)                  # 10 mm a frame away from the person
    drift[:, 1] += np.linspace(0.0, 150.0, T)
    m = _monitor(T, LostSettings())                            # the defaults: ratio 0.8 over 10 frames
    fired = [m.update(i, drift[i], obs, False) for i in range(T)]
    assert np.isnan(m.coverage_mean[:9]).all() and np.isfinite(m.coverage_mean[9:]).all()
    np.testing.assert_allclose(m.coverage_mean[9], m.coverage[:10].mean())
    first = int(np.argmax(m.off))
    assert 9 < first < 20 and m.coverage[first] > 0.4 and m.overlap[first] > 0.4   # well above the floor
    assert m.off[first:].all() and fired.index(True) == first + 4
    floor = _monitor(T, LostSettings(coverage_ratio=0.0))      # the fade off: rule 3, the floor alone
    [floor.update(i, drift[i], obs, False) for i in range(T)]
    assert int(np.argmax(floor.off)) > first + 4
    # a good track: the estimate on the person, jittered by 20 mm and 0.05 rad: never off
    rng = np.random.default_rng(0)
    good = np.tile(x, (T, 1))
    good[:, :3] += rng.normal(0.0, 20.0, (T, 3))
    good[:, 6:] += rng.normal(0.0, 0.05, (T, good.shape[1] - 6))
    ok = _monitor(T, LostSettings())
    assert not any(ok.update(i, good[i], obs, False) for i in range(T)) and not ok.off.any()
    assert np.nanmin(ok.coverage_mean) > 0.8 * np.nanmax(ok.coverage_mean)
    # a re-start begins the window and the best afresh
    m.reset()
    m.update(T - 1, x, obs, False)
    assert m.best == -np.inf and not m.off[T - 1]


def test_bad_coverage_fade_settings_are_one_line_errors(tmp_path):
    for text, expected in [("coverage_ratio: 1.5", "tracker.lost.coverage_ratio: 1.5 is out of range; must be <= 1"),
                           ("coverage_ratio: -0.1", "tracker.lost.coverage_ratio: -0.1 is out of range; must be >= 0"),
                           ("coverage_window: 0", "tracker.lost.coverage_window: 0 is out of range; must be >= 1"),
                           ("coverage_window: 2.5", "tracker.lost.coverage_window: expected an integer, got 2.5")]:
        p = tmp_path / "bad.yaml"
        p.write_text(f"tracker:\n  lost:\n    {text}\n")
        with pytest.raises(InputError) as e:
            load_config(p)
        assert expected in str(e.value) and "\n" not in str(e.value), str(e.value)
    p.write_text("tracker: {lost: {coverage_ratio: 0}}\n")     # 0 turns the fade off
    ok = load_config(p)
    assert ok.tracker.lost.coverage_ratio == 0.0 and ok.tracker.lost.coverage_window == 10


def _lost(out, key):
    with h5py.File(out / "jobs" / f"{key}.h5", "r") as f:
        return f["lost"][()], f["reinit"][()], f["coverage"][()], f["estimates"][()], f["errors"][()]


def test_good_track_is_not_lost(tiny_run, tmp_path, capsys):
    out = tmp_path / "good"
    shutil.copytree(tiny_run, out, ignore=shutil.ignore_patterns("jobs", "report.md", "results.h5"))
    run_all(load_config(TINY, {"output": str(out), "evaluation": {"runs": 1},
                               "tracker": {"frames": 6, "lost": {"frames": 2}}}))
    assert "lost:" not in capsys.readouterr().err
    for key in ("baseline__BW1-BW2__s0", "crbm__BW1-BW2__s0"):
        lost, reinit, cov, _, _ = _lost(out, key)
        assert not lost.any() and not reinit.any() and np.all(cov > 0.3), (key, cov)
    assert "## Lost and found" not in (out / "report.md").read_text()


def test_diverged_track_is_lost_and_found_again(tiny_run, tmp_path, capsys):
    out = tmp_path / "diverged"
    shutil.copytree(tiny_run, out, ignore=shutil.ignore_patterns("jobs", "report.md", "results.h5"))
    over = {"output": str(out), "evaluation": {"runs": 1},
            "tracker": {"frames": 8, "methods": ["baseline"], "diffusion": {"angle": 10.0}, "lost": {"frames": 2}}}
    run_all(load_config(TINY, over))
    lines = [ln for ln in capsys.readouterr().err.splitlines() if "lost:" in ln]
    assert len(lines) == 1 and "lost at frames 2-7" in lines[0] and "reinit: true" in lines[0], lines
    lost, reinit, cov, _, err = _lost(out, "baseline__BW1-BW2__s0")
    assert lost.all() and not reinit.any()
    report = (out / "report.md").read_text()
    assert "## Lost and found" in report and "| baseline | 1 | 1 | 6 | 0 | seed 0: 2-7 |" in report
    # re-started by search where the rule fires (frame 3): its estimate there is the found person
    over["tracker"]["lost"] = {"frames": 2, "reinit": True, "max_reinit": 1}
    run_all(load_config(TINY, over))
    lines = [ln for ln in capsys.readouterr().err.splitlines() if "lost:" in ln]
    assert len(lines) == 1 and "re-initialised by search at frame 3" in lines[0], lines
    lost2, reinit2, cov2, est2, err2 = _lost(out, "baseline__BW1-BW2__s0")
    assert reinit2.tolist() == [False, True, False, False, False, False]
    assert err2[1] < 0.5 * err[1] and err2[1] < 150.0, (err2, err)         # frame 3: the search found the person


def test_report_shows_the_search_start(tiny_run, tmp_path):
    out = tmp_path / "start"
    shutil.copytree(tiny_run, out, ignore=shutil.ignore_patterns("jobs", "report.md", "results.h5"))
    run_all(load_config(TINY, {"output": str(out), "evaluation": {"runs": 1},
                               "tracker": {"frames": 6, "methods": ["baseline"], "init": "search",
                                           "search": {"frames": 4, "rounds": 1}}}))
    report = (out / "report.md").read_text()
    assert "## Start (automatic search)" in report and "![The start over each camera](start.png)" in report
    with h5py.File(out / "jobs" / "baseline__BW1-BW2__s0.h5", "r") as f:
        heading, height = f.attrs["start_heading"], f.attrs["start_height"]
        assert f.attrs["start_decided_by"] in ("travel", "likelihood") and np.isfinite(f.attrs["start_score"])
    assert f"| Body height | {height:.0f} mm |" in report and f"{np.degrees(heading) % 360:.0f}°" in report
    import cv2
    sheet = cv2.imread(str(out / "start.png"))
    assert sheet.shape == (240, 640, 3) and sheet.std() > 10          # two 320×240 cameras side by side


def test_restart_rows_carry_the_frames_before():
    """The re-start's rows (frames t−1, t) come from a filter over the frames up to t, not the one-frame pose twice:
    the CRBM left the person from that copied rest pose (docs/RESULTS.md §6, deliberately wrong starts)."""
    T, v = 6, np.array([25.0, 0.0])
    walk = np.tile(rest_pose(BODY), (T, 1))
    walk[:, 0] = -100.0 + v[0] * np.arange(T)
    swing = 0.6 * np.sin(0.5 * np.arange(T) - 1.0)
    walk[:, DOF_INDEX["l_hip_y"]], walk[:, DOF_INDEX["r_hip_y"]] = -swing, swing
    cams = CAMS + [look_at(f"C{i + 2}", p, (0, 0, 950), focal=700.0)
                   for i, p in enumerate([(-3000, 0, 1800), (0, -3500, 1800)])]
    obs = make_synthetic_observation(walk, BODY, cams, scale=0.25)
    lik = PoseLikelihood(BODY, LikelihoodSettings())
    pose = rest_pose(BODY)
    pose[:2] = walk[-1, :2]                                    # the one-frame search's pose on frame t = 5
    args = (obs, lik.bind, T - 1, 20, DiffusionSettings().std(), 3, 100)
    rows = restart_rows(pose, *args, np.random.default_rng(0), velocity=v)
    assert rows.shape == (2, 40) and np.all(np.isfinite(rows))
    np.testing.assert_allclose(rows[1, :2] - rows[0, :2], v)  # oldest first, one travel step apart
    assert np.linalg.norm(rows[1, :2] - walk[-1, :2]) < 150.0 and abs(rows[1, ROOT_YAW]) < 0.5
    assert not np.allclose(rows[0, 6:], rows[1, 6:])           # the joints move between the rows
    assert not np.allclose(rows[1, 6:], pose[6:])              # and are the filter's, not the rest pose's
    one = np.repeat(pose[None], 2, axis=0)
    one[0, :2] -= v
    refused = restart_rows(pose, *args, np.random.default_rng(0), velocity=v, accept=lambda x: False)
    np.testing.assert_array_equal(refused, one)                # refused (off the person): the one-frame rows
    first = restart_rows(pose, obs, lik.bind, 0, 20, DiffusionSettings().std(), 3, 100, np.random.default_rng(0))
    np.testing.assert_array_equal(first, np.repeat(pose[None], 2, axis=0))   # frame 0: nothing before it


def test_runs_made_by_an_earlier_lost_rule_are_not_counted_and_say_so():
    from fasttrack.experiment.collect import _lost_row
    from fasttrack.evaluation.report import lost_lines
    from fasttrack.tracking.lost import LOST_RULE
    frames = np.arange(2, 8)
    now = {"seed": 0, "frames": frames, "lost": np.array([0, 0, 1, 1, 0, 0], bool), "lost_rule": LOST_RULE}
    old = {"seed": 1, "frames": frames, "lost": np.ones(6, bool), "lost_rule": LOST_RULE - 1}
    row = _lost_row("crbm", [now, old])
    assert (row.runs, row.runs_lost, row.lost_frames) == (2, 1, 2)
    assert row.where == "seed 0: 4-5; seeds 1: made by an earlier lost rule, not counted (delete their job files to rerun)"
    quiet = _lost_row("crbm", [dict(old, seed=3)])
    assert quiet.runs_lost == 0 and "earlier lost rule" in quiet.where
    assert any("earlier lost rule" in ln for ln in lost_lines([quiet], 5, 0.3, 0.3))
