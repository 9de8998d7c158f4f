"""The 15-marker error on hand-computed cases; the report and the figures get written."""
import cv2
import numpy as np
import pytest

from fasttrack.body.model import MARKERS
from fasttrack.errors import InputError
from fasttrack.evaluation.metrics import (MethodErrors, frame_errors, lost_frame, marker_errors, mean_std,
                                          per_marker_error, sequence_error)
from fasttrack.evaluation.plots import plot_component_posterior, plot_frame_errors, plot_per_camera
from fasttrack.evaluation.report import render_report, write_report


def _truth(T=4):
    return np.arange(T * 15 * 3, dtype=float).reshape(T, 15, 3)


def test_marker_and_frame_errors_by_hand():
    gt = _truth(2)
    est = gt.copy()
    est[0, 3] += [3.0, 4.0, 0.0]            # 5 mm on one marker of frame 0
    est[1] += [0.0, 0.0, 2.0]               # 2 mm on every marker of frame 1
    e = marker_errors(est, gt)
    assert e.shape == (2, 15)
    assert e[0, 3] == pytest.approx(5.0) and e[0].sum() == pytest.approx(5.0)
    np.testing.assert_allclose(frame_errors(est, gt), [5.0 / 15, 2.0])
    assert sequence_error(frame_errors(est, gt)) == pytest.approx((5.0 / 15 + 2.0) / 2)
    np.testing.assert_allclose(per_marker_error(e)[3], (5.0 + 2.0) / 2)


def test_missing_truth_markers_are_left_out():
    gt = _truth(2)
    gt[0, 0] = np.nan                       # a mocap drop-out
    gt[1] = np.nan                          # a whole frame missing
    est = np.nan_to_num(gt) + [1.0, 0.0, 0.0]
    f = frame_errors(est, gt)
    assert f[0] == pytest.approx(1.0) and np.isnan(f[1])
    assert sequence_error(f) == pytest.approx(1.0)


def test_shape_mismatch_is_an_input_error():
    with pytest.raises(InputError, match="line up"):
        marker_errors(_truth(3), _truth(4))
    with pytest.raises(InputError, match=r"\(\.\.\., 15, 3\)"):
        marker_errors(np.zeros((3, 14, 3)), np.zeros((3, 14, 3)))


def test_mean_std_and_segments():
    assert mean_std([1.0, 2.0, 3.0]) == pytest.approx((2.0, 1.0))           # ddof = 1
    assert mean_std([4.0]) == (4.0, 0.0)
    f = np.array([[10.0, 10.0, 30.0, 30.0], [20.0, 20.0, 50.0, 50.0]])     # (R=2, T=4)
    np.testing.assert_allclose(sequence_error(f), [20.0, 35.0])
    np.testing.assert_allclose(sequence_error(f, 2, 4), [30.0, 50.0])


def test_lost_frame_by_hand():
    e = np.array([0, 300, 300, 0, 300, 300, 300, 0.0])
    assert lost_frame(e, 200, 3) == 4
    assert lost_frame(e, 200, 2) == 1
    assert lost_frame(e, 200, 4) is None
    assert lost_frame(e, 400, 1) is None
    assert lost_frame([300, np.nan, 300], 200, 2) is None                     # NaN breaks a streak
    assert lost_frame([0, 300, 300], 200, 3) is None                          # cut short by the end


def _method(name, offsets, T=6):
    """R runs whose every marker is off by offsets[r] + t mm in x at frame t."""
    gt = _truth(T)
    est = np.stack([gt + (o + np.arange(T))[:, None, None] * np.array([1.0, 0, 0]) for o in offsets])
    return MethodErrors.from_markers(name, est, gt)


def test_method_errors():
    m = _method("crbm", [10.0, 20.0])
    assert m.runs == 2 and m.frames == 6
    np.testing.assert_allclose(m.frame[1], 20.0 + np.arange(6))
    np.testing.assert_allclose(m.sequence(), [12.5, 22.5])
    assert m.summary() == pytest.approx((17.5, np.std([12.5, 22.5], ddof=1)))
    np.testing.assert_allclose(m.per_marker(), 17.5)
    assert m.lost(21.5, 2) == [None, 2]


def test_report_written(tmp_path):
    methods = [_method("baseline", [100.0, 120.0, 140.0]), _method("crbm", [10.0, 20.0, 30.0])]
    text = render_report(methods, title="walk", segments=[("walk", 0, 3), ("jog", 3, 6)], lost_mm=121.5,
                         lost_frames=2, notes=["synthetic"], figures=[("errors", "errors.png")],
                         config_text="tracker:\n  particles: 10\n")
    assert "| baseline | 122.50 ± 20.00 | 121.00 ± 20.00 | 124.00 ± 20.00 |" in text
    assert "| crbm | 22.50 ± 10.00 |" in text
    assert "walk [0, 3)" in text and "jog [3, 6)" in text
    for name in MARKERS:
        assert f"| {name} |" in text
    assert "| baseline | 2 / 3 | 1 |" in text and "| crbm | 0 / 3 |" in text
    assert "![errors](errors.png)" in text and "particles: 10" in text
    shifted = render_report(methods, segments=[("jog", 3, 6)], lost_mm=121.5, lost_frames=2, frame_offset=2)
    assert "All frames [2, 8)" in shifted and "jog [5, 8)" in shifted and "| baseline | 2 / 3 | 3 |" in shifted
    p = write_report(tmp_path / "report.md", methods, title="walk")
    assert p.read_text().startswith("# walk")
    assert not [f for f in tmp_path.iterdir() if f.name.startswith(".")]      # no temporary left behind


def test_plots_written(tmp_path):
    methods = [_method("baseline", [100.0, 120.0]), _method("crbm", [10.0])]
    paths = [plot_frame_errors(tmp_path / "errors.png", methods, segments=[("jog", 3, 6)], title="walk→jog"),
             plot_component_posterior(tmp_path / "post_area.png", np.array([[3, 1], [2, 2], [0, 4.0]]),
                                      labels=["walk", "jog"]),
             plot_component_posterior(tmp_path / "post_heat.png", np.random.default_rng(0).random((20, 10)),
                                      kind="heat"),
             plot_per_camera(tmp_path / "cams.png", {"C1": methods, "C2": methods[:1]})]
    for p in paths:
        img = cv2.imread(str(p))
        assert img is not None and img.shape[0] > 100 and img.shape[1] > 100 and img.std() > 0
    with pytest.raises(ValueError, match="labels"):
        plot_component_posterior(tmp_path / "bad.png", np.ones((3, 2)), labels=["a"])
    assert not (tmp_path / "bad.png").exists()
