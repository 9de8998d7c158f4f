"""mocap6 takes and per-frame label files (fasttrack.motion.labels, datasets.load_sequences)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fasttrack.errors import InputError
from fasttrack.motion.labels import MOCAP6_CODES, code_names, frame_codes, read_label_file, source_timing

ROOT = Path(__file__).resolve().parents[1]
M6 = ROOT / "data/mocap/cmu/mocap6"
ASF = ROOT / "data/mocap/cmu/amc/35/35.asf"


def test_label_index_to_frames_120_and_30_fps():
    codes = np.arange(206) % 12 + 1          # a distinct-ish code per 0.1 s
    # at the source rate (120 fps, no T-pose): label i covers frames 12i .. 12i+11
    fc = frame_codes(codes, 2465, 120.0, 120.0, 2465)
    f = np.arange(2465)
    np.testing.assert_array_equal(fc, codes[f // 12])
    # at 30 fps: frame f is source frame 4f, label floor(4f/12)
    fc30 = frame_codes(codes, 617, 30.0, 120.0, 2465)
    f = np.arange(617)
    np.testing.assert_array_equal(fc30, codes[(4 * f) // 12])
    # a dropped T-pose of n0 frames shifts the source time: frame f is source frame n0 + 4f
    fcs = frame_codes(codes, 600, 30.0, 120.0, 2465, tpose=7)
    np.testing.assert_array_equal(fcs, codes[(7 + 4 * np.arange(600)) // 12])


def test_shipped_label_files_fit_their_takes():
    for take, n in (("13_30", 2465), ("13_31", 3017)):
        codes = read_label_file(M6 / "truelabels" / f"{take}.txt")
        fps, n0, n_src = source_timing(str(M6 / f"{take}.amc"), str(ASF))
        assert fps == 120.0 and n_src == n and n0 == 0          # no fps header: the CMU 120 fps
        assert codes.size == int(np.ceil(n / 12))
        assert set(codes.tolist()) <= set(MOCAP6_CODES)


def test_bad_label_files_are_one_line_errors(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("1 1 2 x 3\n")
    with pytest.raises(InputError) as e:
        read_label_file(bad)
    msg = str(e.value)
    assert str(bad) in msg and "item 4" in msg and "\n" not in msg
    short = tmp_path / "short.txt"
    short.write_text(" ".join(["1"] * 100))
    with pytest.raises(InputError) as e:
        frame_codes(read_label_file(short), 617, 30.0, 120.0, 2465, path=short)
    assert str(short) in str(e.value) and "206" in str(e.value) and "\n" not in str(e.value)
    empty = tmp_path / "empty.txt"
    empty.write_text("\n")
    with pytest.raises(InputError, match="no label codes"):
        read_label_file(empty)
    with pytest.raises(InputError, match="13"):
        code_names([1, 13], None, "x.txt")
    assert code_names([2, 7], {2: "jog", 7: "reach"}) == ["jog", "reach"]


def _spec(**kw):
    from fasttrack.motion.settings import SequenceSpec
    base = dict(file=M6 / "13_31.amc", skeleton=ASF, label="exercise", labels=M6 / "truelabels/13_31.txt")
    base.update(kw)
    return SequenceSpec(**base)


def test_sequence_segments_follow_the_label_file():
    from fasttrack.motion.datasets import load_sequences
    codes = read_label_file(M6 / "truelabels/13_31.txt")
    (seq,) = load_sequences([_spec(start=350, stop=575)], 30.0)
    assert seq.n_frames == 225
    want = [MOCAP6_CODES[int(codes[(4 * (350 + f)) // 12])] for f in range(225)]
    assert list(seq.frame_labels) == want
    assert [s[0] for s in seq.segments] == ["twist", "jog", "armcircle"]
    # training windows take the label of their target frame
    from fasttrack.motion.windows import build_training_set
    X, H, lab, names, _ = build_training_set([seq], order=1)
    assert names == ("twist", "jog", "armcircle")
    np.testing.assert_array_equal(np.array(names)[lab], np.array(want)[2:])


def test_label_file_of_another_take_is_rejected():
    from fasttrack.motion.datasets import load_sequences
    with pytest.raises(InputError, match="13_30.txt.*252"):
        load_sequences([_spec(labels=M6 / "truelabels/13_30.txt", stop=100)], 30.0)


def test_config_with_labels_checks(tmp_path):
    from fasttrack.config import load_config
    cfg = load_config(ROOT / "configs/multi_activity.yaml")
    assert cfg.data.train[0].labels == M6 / "truelabels/13_30.txt"
    assert cfg.data.test[0].label_rate == 10.0 and cfg.data.test[0].label_names is None
