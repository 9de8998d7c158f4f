"""The take folder (fasttrack.take): the studio writes it, read_take reads it back; missing pieces."""
from __future__ import annotations

import dataclasses
import shutil
import subprocess
import sys

import numpy as np
import pytest

from fasttrack.body.model import body_from_lengths
from fasttrack.errors import InputError
from fasttrack.studio.actor import build_actor, demo_walk
from fasttrack.studio.rig import preset
from fasttrack.studio.settings import StudioSettings
from fasttrack.studio.take import load_take_folder, write_take
from fasttrack.take import RIG_FILE, TRUTH_FILE, Take, Truth, read_take, read_video

N = 3


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """A 3-frame, 2-camera take (one grey, one colour, lossless video) and the truth it was given."""
    folder = tmp_path_factory.mktemp("take") / "take"
    sk, R, t = demo_walk(N)
    rng = np.random.default_rng(1)
    truth = Truth(name="demo", fps=30.0, markers=rng.normal(size=(N, 15, 3)), poses=rng.normal(size=(N, 40)),
                  body=body_from_lengths(1700.0), joint_names=tuple(sk.names), joint_positions=t, source="demo.bvh",
                  seed=4, frame_start=2, world_offset=np.array([1.0, 2.0, 0.0]), residual_mm=1.5, label="walk")
    st = StudioSettings(seed=4, background_frames=2, fps=30.0, codec="FFV1")
    rig = dataclasses.replace(preset("humaneva").select(["BW1", "C1"]).resized(64, 48), fps=30.0)
    write_take(folder, rig, st, build_actor(sk, R, t, st.clothing), truth)
    return folder, rig, truth


def test_studio_write_then_take_read_round_trip(written):
    folder, rig, truth = written
    take = read_take(folder)
    assert isinstance(take, Take) and take.has_truth and take.path == folder
    assert take.names == ("BW1", "C1") and take.fps == 30.0 and take.n_frames == N and take.name == "demo"
    for c0, c1 in zip(rig.cameras, take.cameras):
        assert (c0.name, c0.width, c0.height, c0.grey) == (c1.name, c1.width, c1.height, c1.grey)
        for k in ("fc", "cc", "R", "T", "kc"):
            assert np.allclose(getattr(c0, k), getattr(c1, k), rtol=0, atol=1e-9)
    for k in ("markers", "poses", "joint_positions", "world_offset"):
        assert np.array_equal(getattr(take.truth, k), getattr(truth, k))
    assert np.array_equal(take.body.radii, truth.body.radii) and take.markers is take.truth.markers
    assert take.segments == (("walk", 0, N),) and not take.synthetic
    assert take.info["frames"] == N and take.info["seed"] == 4
    assert take.read_video("BW1").shape == (N, 48, 64) and take.read_video("C1").shape == (N, 48, 64, 3)
    assert take.read_plates(1).shape == (2, 48, 64, 3)
    assert np.array_equal(read_video(take.videos["BW1"], grey=True), take.read_video("BW1"))
    with pytest.raises(InputError, match="no camera 'BW9'"):
        take.camera("BW9")
    # the old studio-side name reads the same take
    old = load_take_folder(folder)
    assert old.names == take.names and np.array_equal(old.markers, take.markers)


def _copy(written, tmp_path):
    dest = tmp_path / "t"
    shutil.copytree(written[0], dest)
    return dest


def test_a_take_without_truth_reads_with_no_ground_truth(written, tmp_path):
    folder = _copy(written, tmp_path)
    (folder / TRUTH_FILE).unlink()
    take = read_take(folder)
    assert not take.has_truth and take.truth is None
    assert take.markers is None and take.poses is None and take.body is None
    assert take.segments == () and not take.synthetic and take.name == "t" and take.n_frames == N
    with pytest.raises(InputError, match=r"truth\.h5: no ground-truth file") as e:
        read_take(folder, need_truth=True)
    assert str(folder / TRUTH_FILE) in str(e.value)


@pytest.mark.parametrize("piece", ["rig.json", "video/C1.avi", "background/BW1.avi", "calibration/C1.cal"])
def test_a_missing_piece_is_a_one_line_error_naming_its_file(written, tmp_path, piece):
    folder = _copy(written, tmp_path)
    (folder / piece).unlink()
    with pytest.raises(InputError) as e:
        read_take(folder)
    msg = str(e.value)
    assert str(folder / piece) in msg and "\n" not in msg and "Traceback" not in msg


def test_not_a_folder_and_an_unreadable_truth_are_one_line_errors(written, tmp_path):
    with pytest.raises(InputError, match="no such take folder"):
        read_take(tmp_path / "nowhere")
    folder = _copy(written, tmp_path)
    (folder / TRUTH_FILE).write_bytes(b"not hdf5")
    with pytest.raises(InputError, match="not a ground-truth file") as e:
        read_take(folder)
    assert "\n" not in str(e.value)
    assert (folder / RIG_FILE).is_file()


def test_reading_a_take_imports_nothing_of_the_studio():
    code = ("import sys, fasttrack.take, fasttrack.tracking.initial, fasttrack.tracking.scoring; "
            "bad = sorted(m for m in sys.modules if m.startswith('fasttrack.studio')); "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)
