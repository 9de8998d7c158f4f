"""Sequences, windows, labels, joins, loading (with a stand-in retargeter) and the data: settings."""
import dataclasses
from pathlib import Path
import types

import numpy as np
import pytest

from fasttrack.body.kinematics import pose_markers
from fasttrack.body.model import DOF_INDEX, N_DOF, ROOT_XY, ROOT_YAW, ROOT_Z, body_from_lengths
from fasttrack.schema import from_dict
from fasttrack.errors import InputError
from fasttrack.motion import datasets as ds
from fasttrack.motion.datasets import Sequence, join, load_sequences, split_by_name, split_random
from fasttrack.motion.windows import build_training_set, training_set, window_labels, windows
from fasttrack.motion.representation import ABSOLUTE_DOF, Normalizer, to_invariant
from fasttrack.motion.settings import DataSettings, SequenceSpec

RX, RY = ROOT_XY
BODY = body_from_lengths(1720.0)


def gait(T, speed, yaw0=0.0, turn=0.0, start=(0.0, 0.0), phase=0.0, amp=0.4, height=1000.0):
    """A crude gait: forward steps along a (slowly turning) heading, swinging legs and arms."""
    p = np.zeros((T, N_DOF))
    p[:, ROOT_YAW] = yaw0 + turn * np.arange(T)
    p[0, RX], p[0, RY] = start
    for t in range(1, T):
        p[t, RX] = p[t - 1, RX] + speed * np.cos(p[t - 1, ROOT_YAW])
        p[t, RY] = p[t - 1, RY] + speed * np.sin(p[t - 1, ROOT_YAW])
    ph = phase + np.arange(T) * 0.3
    p[:, ROOT_Z] = height + 15 * np.cos(2 * ph)
    p[:, DOF_INDEX["l_hip_y"]] = -amp * np.sin(ph)
    p[:, DOF_INDEX["r_hip_y"]] = amp * np.sin(ph)
    p[:, DOF_INDEX["l_knee_y"]] = amp * (1 + np.sin(ph + 1))
    p[:, DOF_INDEX["r_knee_y"]] = amp * (1 - np.sin(ph + 1))
    p[:, DOF_INDEX["l_shoulder_y"]] = 0.5 * amp * np.sin(ph)
    p[:, DOF_INDEX["r_elbow_y"]] = -0.5 - 0.2 * np.sin(ph)
    return p


def make_seq(name, label, poses, body=BODY, fps=30.0, **kw):
    return Sequence(name=name, label=label, fps=fps, poses=poses, markers=pose_markers(poses, body), body=body, **kw)


# ---------------------------------------------------------------------------------------------- sequences

def test_sequence_segments_normalised_and_sliced():
    s = make_seq("a", "walk", gait(10, 20.0), segments=(("jog", 6, 99), ("turn", 2, 4)))
    assert s.segments == (("walk", 0, 2), ("turn", 2, 4), ("walk", 4, 6), ("jog", 6, 10))
    assert list(s.frame_labels) == ["walk"] * 2 + ["turn"] * 2 + ["walk"] * 2 + ["jog"] * 4
    assert s.labels == ("walk", "turn", "jog")
    c = s.slice(3, 8)
    assert c.n_frames == 5 and c.segments == (("turn", 0, 1), ("walk", 1, 3), ("jog", 3, 5))
    np.testing.assert_array_equal(c.poses, s.poses[3:8])
    assert make_seq("b", "box", gait(4, 0.0)).segments == (("box", 0, 4),)
    with pytest.raises(ValueError, match="markers"):
        Sequence("x", "walk", 30.0, np.zeros((4, N_DOF)), np.zeros((3, 15, 3)), BODY)


# ---------------------------------------------------------------------------------------------- windows

def naive_windows(seqs, N):
    X, H, si, ti = [], [], [], []
    for s, z in enumerate(seqs):
        for t in range(N, len(z)):
            X.append(z[t])
            H.append(np.concatenate([z[t - 1 - k] for k in range(N)]))
            si.append(s)
            ti.append(t)
    return np.array(X), np.array(H), np.array(si), np.array(ti)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_windows_layout_and_boundaries(order):
    D = 4
    lengths = [7, order, order + 1, 0, 5]           # a sequence of L <= order gives no window
    seqs = [1000.0 * s + np.arange(L)[:, None] + 0.125 * np.arange(D)[None, :] for s, L in enumerate(lengths)]
    X, H, si, ti = windows(seqs, order)
    Xn, Hn, sin_, tin = naive_windows(seqs, order)
    np.testing.assert_array_equal(X, Xn)
    np.testing.assert_array_equal(H, Hn)
    np.testing.assert_array_equal(si, sin_)
    np.testing.assert_array_equal(ti, tin)
    assert X.shape == (sum(max(L - order, 0) for L in lengths), D) and H.shape == (X.shape[0], order * D)
    assert 1 not in si and 3 not in si and np.sum(si == 2) == 1
    # every history row comes from the same sequence as its target (the thousands digit), and H[:, :D] = x_{t-1}
    assert np.all(np.floor(H / 1000.0) == np.floor(X[:, :1] / 1000.0))
    np.testing.assert_array_equal(H[:, :D], X - 1.0)
    np.testing.assert_array_equal(H[:, (order - 1) * D:], X - order)
    assert H.flags.c_contiguous and X.dtype == np.float64 and si.dtype == np.int64


def test_windows_empty_and_errors():
    X, H, si, ti = windows([np.zeros((2, 3))], 2)
    assert X.shape == (0, 3) and H.shape == (0, 6) and si.shape == (0,)
    with pytest.raises(ValueError, match="order"):
        windows([np.zeros((5, 3))], 0)
    with pytest.raises(ValueError, match="width"):
        windows([np.zeros((5, 3)), np.zeros((5, 4))], 1)


def test_window_labels_follow_the_target_frame():
    a = make_seq("a", "walk", gait(6, 20.0), segments=(("jog", 3, 6),))
    b = make_seq("b", "box", gait(4, 0.0))
    inv = [to_invariant(s.poses) for s in (a, b)]            # 5 and 3 rows
    X, H, si, ti = windows(inv, 2)
    labels, names = window_labels([a, b], si, ti)
    # a: targets are invariant rows 2,3,4 = pose frames 3,4,5 (all jog); b: row 2 = frame 3
    assert names == ("jog", "box")
    np.testing.assert_array_equal(labels, [0, 0, 0, 1])
    labels2, names2 = window_labels([a, b], si, ti, label_names=("box", "walk", "jog"))
    np.testing.assert_array_equal(labels2, [2, 2, 2, 0])
    with pytest.raises(InputError, match="not among"):
        window_labels([a, b], si, ti, label_names=("walk",))


def test_build_training_set():
    a = make_seq("a", "walk", gait(40, 20.0))
    b = make_seq("b", "jog", gait(25, 55.0, yaw0=2.0, turn=0.05))
    c = make_seq("c", "jog", gait(3, 55.0))                 # 2 invariant rows: no order-2 window
    X, H, labels, names, norm = build_training_set([a, b, c], order=2)
    inv = [to_invariant(s.poses) for s in (a, b, c)]
    ref = Normalizer.fit(inv)
    np.testing.assert_array_equal(norm.mean, ref.mean)
    np.testing.assert_array_equal(norm.std, ref.std)
    assert X.shape == (37 + 22, N_DOF) and H.shape == (59, 2 * N_DOF)
    np.testing.assert_allclose(X[0], ref.encode(inv[0][2]))
    np.testing.assert_allclose(H[0, N_DOF:], ref.encode(inv[0][0]))
    np.testing.assert_allclose(X[37], ref.encode(inv[1][2]))
    assert names == ("walk", "jog")
    np.testing.assert_array_equal(labels, [0] * 37 + [1] * 22)
    with pytest.raises(InputError, match="model.order"):
        build_training_set([c], order=2)
    with pytest.raises(InputError, match="no training sequences"):
        build_training_set([], order=1)


# ---------------------------------------------------------------------------------------------- joins

@pytest.mark.parametrize("blend", [0, 1, 6])
def test_join_continues_a_and_moves_b_rigidly(blend):
    a = make_seq("walk1", "walk", gait(30, 20.0, yaw0=0.3, turn=0.01, start=(500.0, -200.0)), segments=())
    b = make_seq("jog1", "jog", gait(25, 50.0, yaw0=-2.5, turn=-0.02, start=(-3000.0, 4000.0), phase=1.0,
                                     height=980.0), segments=(("jog_fast", 20, 25),))
    j = join(a, b, blend)
    Ta, Tb = 30, 25
    assert j.synthetic and j.n_frames == Ta + Tb and j.name == "walk1+jog1" and j.label == "walk+jog"
    assert j.segments == (("walk", 0, Ta), ("jog", Ta, Ta + 20), ("jog_fast", Ta + 20, Ta + Tb))
    np.testing.assert_array_equal(j.poses[:Ta], a.poses)
    np.testing.assert_array_equal(j.markers[:Ta], a.markers)
    vj, va, vb = to_invariant(j.poses), to_invariant(a.poses), to_invariant(b.poses)
    # after the blend, b's own steps and absolute angles; b is moved rigidly on the ground
    np.testing.assert_allclose(vj[Ta - 1 + blend + 1:], vb[blend:], rtol=0, atol=1e-9)
    # the step into b's first frame blends a's last step with b's first one
    w0 = 1.0 / (blend + 1)
    np.testing.assert_allclose(vj[Ta - 1, [RX, RY, ROOT_YAW]], (1 - w0) * va[-1, [RX, RY, ROOT_YAW]]
                               + w0 * vb[0, [RX, RY, ROOT_YAW]], atol=1e-9)
    # absolute dims at the join: a linear blend from a's last frame to b
    for jj in range(min(blend, Tb)):
        w = (jj + 1) / (blend + 1)
        np.testing.assert_allclose(j.poses[Ta + jj, ABSOLUTE_DOF],
                                   (1 - w) * a.poses[-1, ABSOLUTE_DOF] + w * b.poses[jj, ABSOLUTE_DOF], atol=1e-12)
    # no jump: the join step is no larger than the largest step of either part
    step = np.linalg.norm(np.diff(j.poses[:, [RX, RY]], axis=0), axis=1)
    assert step[Ta - 1] <= 50.0 + 1e-9
    # markers: after the blend they are b's markers moved with the body (= FK of the joined poses here)
    np.testing.assert_allclose(j.markers[Ta + blend:], pose_markers(j.poses[Ta + blend:], BODY), rtol=0, atol=1e-6)
    # during the blend they lie between a's last markers and b's (both moved onto the new root): near FK
    if blend:
        err = np.linalg.norm(j.markers[Ta:Ta + blend] - pose_markers(j.poses[Ta:Ta + blend], BODY), axis=-1)
        assert err.max() < 60.0


def test_join_blends_angles_along_the_shorter_arc():
    k = DOF_INDEX["l_shoulder_z"]
    pa, pb = gait(10, 20.0), gait(10, 20.0)
    pa[:, k] = 3.0
    pb[:, k] = -3.0                    # 0.28 rad away from 3.0 across ±π, 6 rad the long way
    j = join(make_seq("a", "walk", pa), make_seq("b", "walk", pb), blend=4)
    steps = np.diff(j.poses[:, k])
    wrap = np.angle(np.exp(1j * steps))
    assert np.all(np.abs(wrap) < 0.1)
    np.testing.assert_allclose(np.exp(1j * j.poses[10:14, k]),
                               np.exp(1j * (3.0 + (2 * np.pi - 6.0) * np.arange(1, 5) / 5)), atol=1e-12)
    np.testing.assert_array_equal(j.poses[14:, k], -3.0)


def test_join_errors():
    a = make_seq("a", "walk", gait(10, 20.0))
    with pytest.raises(InputError, match="fps"):
        join(a, make_seq("b", "jog", gait(10, 50.0), fps=60.0), 3)
    with pytest.raises(InputError, match="different bodies"):
        join(a, make_seq("b", "jog", gait(10, 50.0), body=body_from_lengths(1600.0)), 3)
    with pytest.raises(InputError, match="at least 2"):
        join(a, make_seq("b", "jog", gait(1, 50.0)), 3)


def test_splits():
    seqs = [make_seq(n, "walk", gait(3, 1.0)) for n in "abcde"]
    kept, held = split_by_name(seqs, ["d", "b"])
    assert [s.name for s in kept] == ["a", "c", "e"] and [s.name for s in held] == ["b", "d"]
    with pytest.raises(InputError, match="zz"):
        split_by_name(seqs, ["zz"])
    tr, te = split_random(seqs, 0.4, np.random.default_rng(0))
    assert len(te) == 2 and len(tr) == 3 and {s.name for s in tr} | {s.name for s in te} == set("abcde")
    tr2, te2 = split_random(seqs, 0.4, np.random.default_rng(0))
    assert [s.name for s in te2] == [s.name for s in te]
    assert len(split_random(seqs, 0.01, np.random.default_rng(1))[1]) == 1


# ---------------------------------------------------------------------------------------------- loading

class FakeRetarget:
    """Stands in for fasttrack.motion.retarget: load_take returns a synthetic Retargeted and counts calls."""

    def __init__(self, T=50, nan_frame=None):
        self.calls = []
        self.T = T
        self.nan_frame = nan_frame

    def load_take(self, path, fps, skeleton=None, name=None):
        self.calls.append((path, fps, skeleton))
        poses = gait(self.T, 1000.0 / fps)
        if self.nan_frame is not None:
            poses[self.nan_frame, 7] = np.nan
        return types.SimpleNamespace(name=name, fps=fps, poses=poses, markers=pose_markers(poses, BODY),
                                     body=BODY, residual_mm=12.5)


@pytest.fixture
def fake(monkeypatch):
    f = FakeRetarget()
    monkeypatch.setattr(ds, "load_take", f.load_take)
    ds._load_take_memo.cache_clear()
    yield f
    ds._load_take_memo.cache_clear()


@pytest.fixture
def takes(tmp_path):
    for n in ("w1.bvh", "w2.bvh", "j1.amc", "s.asf"):
        (tmp_path / n).write_text("stand-in")
    return tmp_path


def test_load_sequences_cut_label_and_memoise(fake, takes):
    specs = [SequenceSpec(file=takes / "w1.bvh", label="walk", start=5, stop=25,
                          segments=from_dict(SequenceSpec, {"file": "x", "segments": [
                              {"label": "turn", "start": 20}]}).segments),
             SequenceSpec(file=takes / "j1.amc", label="jog", skeleton=takes / "s.asf", name="jog_a")]
    seqs = load_sequences(specs, 30.0)
    a, b = seqs
    assert a.name == "w1" and a.n_frames == 20 and a.segments == (("walk", 0, 15), ("turn", 15, 20))
    ref = gait(50, 1000.0 / 30)
    np.testing.assert_array_equal(a.poses, ref[5:25])
    np.testing.assert_allclose(a.markers, pose_markers(ref[5:25], BODY))
    assert b.name == "jog_a" and b.n_frames == 50 and b.label == "jog" and b.residual_mm == 12.5
    assert fake.calls[1][2] == str((takes / "s.asf").resolve())
    np.testing.assert_array_equal(b.body.offsets, BODY.offsets)
    load_sequences(specs, 30.0)
    assert len(fake.calls) == 2                                   # memoised per (path, fps, skeleton)
    load_sequences(specs[:1], 60.0)
    assert len(fake.calls) == 3
    a.poses[0, 0] = 123.0                                         # a returned sequence is the caller's copy
    assert load_sequences(specs[:1], 30.0)[0].poses[0, 0] == ref[5, 0]


def test_load_sequences_disk_cache(fake, takes):
    spec = [SequenceSpec(file=takes / "w2.bvh", label="walk")]
    first = load_sequences(spec, 30.0, cache_dir=takes / "cache")
    assert len(list((takes / "cache").glob("w2-30fps-*.npz"))) == 1
    ds._load_take_memo.cache_clear()
    again = load_sequences(spec, 30.0, cache_dir=takes / "cache")
    assert len(fake.calls) == 1                                   # read back from disk
    np.testing.assert_array_equal(again[0].poses, first[0].poses)
    np.testing.assert_array_equal(again[0].body.radii, first[0].body.radii)
    assert again[0].body.height == first[0].body.height and again[0].residual_mm == 12.5


def test_load_sequences_errors(fake, takes, monkeypatch):
    with pytest.raises(InputError, match=r"nope.bvh: data.test\[0\].file: no such mocap file"):
        load_sequences([SequenceSpec(file=takes / "nope.bvh")], 30.0, where="data.test")
    with pytest.raises(InputError, match=r"data.train\[1\]: frames 0:80 lie past the end of the take \(50 frames"):
        load_sequences([SequenceSpec(file=takes / "w1.bvh"), SequenceSpec(file=takes / "w2.bvh", stop=80)], 30.0,
                       where="data.train")
    with pytest.raises(InputError, match="skeleton"):
        load_sequences([SequenceSpec(file=takes / "j1.amc", skeleton=takes / "missing.asf")], 30.0)
    fake.nan_frame = 17
    ds._load_take_memo.cache_clear()
    with pytest.raises(InputError, match="frame 17: retargeted pose or marker is NaN"):
        load_sequences([SequenceSpec(file=takes / "w1.bvh", start=2)], 30.0)


def test_settings_and_training_set_and_joins(fake, takes):
    raw = {"fps": 30, "blend": 4,
           "train": [{"file": "w1.bvh", "label": "walk"}, {"file": "j1.amc", "skeleton": "s.asf", "label": "jog"}],
           "test": [{"file": "w2.bvh", "label": "walk", "stop": 30}],
           "join": [{"name": "walk_to_jog", "parts": [{"file": "w2.bvh", "label": "walk", "stop": 20},
                                                       {"file": "j1.amc", "skeleton": "s.asf", "label": "jog"}]},
                    {"name": "three", "blend": 0, "parts": [{"file": "w1.bvh"}, {"file": "w2.bvh"},
                                                             {"file": "j1.amc", "label": "jog"}]}]}
    data = from_dict(DataSettings, raw, file="exp.yaml", base=takes)
    assert data.train[1].skeleton == takes / "s.asf" and data.join[1].blend == 0
    X, H, labels, names, norm = training_set(data, order=3)
    assert names == ("walk", "jog") and X.shape == (2 * (49 - 3), N_DOF) and H.shape == (X.shape[0], 3 * N_DOF)
    np.testing.assert_array_equal(labels, [0] * 46 + [1] * 46)
    assert isinstance(norm, Normalizer)
    # the joins of data.join are built at the Clip level, as the studio renders them (tests/test_join.py)
    tests = ds.test_sequences(dataclasses.replace(data, join=()))
    assert [s.name for s in tests] == ["w2"] and tests[0].n_frames == 30


def test_spliced_join_of_two_takes_of_one_subject_loads():
    """data.join of transition_35 (two takes of subject 35 whose retargeted bodies differ slightly):
    the test sequences are the studio's clip-level join (4-frame splice: 45 + 28 frames)."""
    from fasttrack.config import load_config
    root = Path(__file__).resolve().parents[1]
    cfg = load_config(root / "configs" / "transition_35.yaml")
    seqs = ds.test_sequences(cfg.data)
    assert [s.name for s in seqs] == ["35_29", "walk_to_jog_35"]
    j = seqs[1]
    assert j.synthetic and j.n_frames == 73
    assert [seg[0] for seg in j.segments] == ["walk", "jog"] and j.segments[0][1:] == (0, 45)


@pytest.mark.parametrize("raw, msg", [
    ({"join": [{"name": "j", "parts": [{"file": "a.bvh"}]}]}, r"data.yaml: join\[0\]: join 'j': needs at least 2"),
    ({"train": [{"file": "a.bvh", "start": 10, "stop": 5}]}, r"train\[0\]: .*stop \(5\) must be greater"),
    ({"blend": -1}, r"blend: -1 is out of range"),
    ({"train": [{"file": "a.bvh", "segmnts": []}]}, r"did you mean 'segments'"),
])
def test_settings_errors(raw, msg):
    with pytest.raises(InputError, match=msg):
        from_dict(DataSettings, raw, file="data.yaml")
