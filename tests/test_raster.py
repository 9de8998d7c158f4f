"""Cone outlines (hulls, long sides) and the scan-line silhouette kernel vs plain NumPy / cv2 / scipy."""
from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from fasttrack.body import body_from_lengths, pose_cones, rest_pose
from fasttrack.errors import InputError
from fasttrack.vision import naive
from fasttrack.vision.camera import look_at
from fasttrack.vision.hull import bridge_sides, convex_hull, long_sides, split_hull, two_polygon_hull
from fasttrack.vision.outline import cone_outlines, ellipse_table
from fasttrack.vision.raster import (foreground_bits, polygons_to_hulls, popcount64, rasterize,
                                     silhouette_counts)
from fasttrack.vision.settings import NEAR_PLANE_MM

H, W = 60, 80


def shoelace(poly) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def random_polygon(rng, kind: str) -> np.ndarray:
    """A counter-clockwise convex polygon of one of several kinds."""
    if kind == "float":
        pts = rng.uniform(-10, [W + 10, H + 10], (12, 2))
    elif kind == "small":
        pts = rng.uniform(0, 3, (6, 2)) + rng.uniform(0, [W, H])
    elif kind == "integer":
        pts = rng.integers(-5, [W + 5, H + 5], (10, 2)).astype(float)
    elif kind == "half":
        pts = rng.integers(0, 2 * W, (8, 2)) / 2.0
    else:   # axis-aligned box with fractional corners
        x0, y0 = rng.uniform(-5, [W, H])
        pts = np.array([[x0, y0], [x0 + 7.5, y0], [x0 + 7.5, y0 + 4.0], [x0, y0 + 4.0]])
    hull = pts[ConvexHull(pts).vertices]            # scipy: counter-clockwise in (x, y)
    assert shoelace(hull) > 0
    return hull


KINDS = ["float", "small", "integer", "half", "box"]


@pytest.mark.parametrize("kind", KINDS)
def test_single_polygon_mask_equals_numpy_reference(kind):
    rng = np.random.default_rng(KINDS.index(kind))
    for _ in range(20):
        poly = random_polygon(rng, kind)
        h, nv = polygons_to_hulls([poly])
        mask = rasterize(h, nv, W, H)[0]
        np.testing.assert_array_equal(mask, naive.polygon_mask(poly, H, W))


def test_exact_small_cases():
    # unit square with corners on pixel centres: the top-left rule keeps exactly one pixel
    sq = np.array([[2.0, 3.0], [3.0, 3.0], [3.0, 4.0], [2.0, 4.0]])
    m = rasterize(*polygons_to_hulls([sq]), W, H)[0]
    assert m.sum() == 1 and m[3, 2] == 1
    # a 4×2 box from (0.5, 0.5): centres x ∈ {1,2,3,4}, y ∈ {1,2}
    box = np.array([[0.5, 0.5], [4.5, 0.5], [4.5, 2.5], [0.5, 2.5]])
    m = rasterize(*polygons_to_hulls([box]), W, H)[0]
    assert m.sum() == 8 and m[1:3, 1:5].all()
    # orientation does not matter
    m2 = rasterize(*polygons_to_hulls([box[::-1]]), W, H)[0]
    np.testing.assert_array_equal(m2, m)
    # degenerate polygons draw nothing
    seg = np.array([[1.0, 1.0], [5.0, 5.0], [3.0, 3.0]])
    assert rasterize(*polygons_to_hulls([seg]), W, H).sum() == 0
    # entirely outside the image
    far = box + 1000.0
    assert rasterize(*polygons_to_hulls([far]), W, H).sum() == 0


def test_areas_match_shoelace_within_boundary_pixels():
    rng = np.random.default_rng(11)
    for _ in range(30):
        pts = rng.uniform([5, 5], [W - 5, H - 5], (10, 2))
        poly = pts[ConvexHull(pts).vertices]
        n = rasterize(*polygons_to_hulls([poly]), W, H)[0].sum()
        perimeter = np.linalg.norm(np.roll(poly, -1, axis=0) - poly, axis=1).sum()
        assert abs(n - shoelace(poly)) <= 0.5 * perimeter + 2


def test_differs_from_cv2_fillconvexpoly_only_on_boundary_pixels():
    rng = np.random.default_rng(12)
    yy, xx = np.mgrid[0:H, 0:W]
    centres = np.stack([xx.ravel(), yy.ravel()], axis=1).astype(float)
    for _ in range(20):
        poly = random_polygon(rng, "float")
        ours = rasterize(*polygons_to_hulls([poly]), W, H)[0]
        cv = naive.cv2_union_mask([poly], H, W)
        diff = np.flatnonzero((ours != cv).ravel())
        if diff.size == 0:
            continue
        # every differing pixel centre lies within 1.5 px of the polygon boundary; cv2 only adds pixels
        dist = np.array([abs(cv2.pointPolygonTest(poly.astype(np.float32)[:, None],
                                                  (float(c[0]), float(c[1])), True)) for c in centres[diff]])
        assert dist.max() <= 1.5
        assert np.all(cv.ravel()[diff] == 1)
        assert diff.size <= 0.1 * max(ours.sum(), 1) + 10


def test_union_counts_equal_reference_counts():
    rng = np.random.default_rng(13)
    fg = (rng.uniform(size=(H, W)) < 0.5).astype(np.uint8)
    fg[:, 40:] = 0
    items = [[random_polygon(rng, KINDS[(i + j) % 5]) for j in range(7)] for i in range(12)]
    V = max(len(p) for it in items for p in it)
    hulls = np.full((len(items), 7, V, 2), np.nan)
    nv = np.zeros((len(items), 7), dtype=np.int64)
    for i, it in enumerate(items):
        for j, p in enumerate(it):
            hulls[i, j, :len(p)] = p
            nv[i, j] = len(p)
    nv[0, 3] = 0                                   # an empty slot
    counts = silhouette_counts(hulls, nv, fg)
    masks = rasterize(hulls, nv, W, H)
    F = fg != 0
    for i, it in enumerate(items):
        ref = naive.union_mask([p for j, p in enumerate(it) if nv[i, j] > 0], H, W) != 0
        np.testing.assert_array_equal(masks[i] != 0, ref)
        assert counts[i].tolist() == [ref.sum(), (ref & ~F).sum(), (F & ~ref).sum()]


@pytest.mark.parametrize("width", [64, 128, 150, 192])
def test_union_counts_at_word_boundaries(width):
    # spans that end on, start on and cross 64-pixel word boundaries, and span three or more words
    rng = np.random.default_rng(15 + width)
    h = 20
    fg = (rng.uniform(size=(h, width)) < 0.4).astype(np.uint8)
    items = []
    for _ in range(10):
        polys = []
        for _ in range(4):
            x0 = float(rng.choice([0, 63, 64, 127.5, 128, width - 1])) + rng.uniform(-1.5, 1.5)
            w = rng.uniform(0.3, 1.2 * width)
            y0, y1 = rng.uniform(-2, h / 2), rng.uniform(h / 2, h + 2)
            polys.append(np.array([[x0, y0], [x0 + w, y0 + rng.uniform(-1, 1)], [x0 + w, y1], [x0, y1]]))
        items.append(polys)
    hulls = np.stack([polygons_to_hulls(it)[0][0] for it in items])
    nv = np.full((len(items), 4), 4, dtype=np.int64)
    counts = silhouette_counts(hulls, nv, fg)
    masks = rasterize(hulls, nv, width, h)
    F = fg != 0
    for i, it in enumerate(items):
        ref = naive.union_mask(it, h, width) != 0
        np.testing.assert_array_equal(masks[i] != 0, ref)
        assert counts[i].tolist() == [ref.sum(), (ref & ~F).sum(), (F & ~ref).sum()]


def test_popcount_and_foreground_bits():
    rng = np.random.default_rng(14)
    from fasttrack._jit import njit

    @njit
    def pc(a):
        out = np.empty(a.shape[0], dtype=np.int64)
        for i in range(a.shape[0]):
            out[i] = popcount64(a[i])
        return out
    a = rng.integers(0, 2 ** 63, 50, dtype=np.uint64) | np.uint64(1 << 63)
    assert pc(a).tolist() == [bin(int(x)).count("1") for x in a]
    f = rng.uniform(size=(3, 70)) < 0.3
    b = foreground_bits(f)
    assert b.shape == (3, 2) and b.dtype == np.uint64
    got = np.array([[(int(b[y, x >> 6]) >> (x & 63)) & 1 for x in range(70)] for y in range(3)])
    np.testing.assert_array_equal(got, f)


def test_raster_input_errors():
    with pytest.raises(InputError, match="hulls"):
        rasterize(np.zeros((2, 3, 2)), np.zeros(3, dtype=np.int64), W, H)
    with pytest.raises(InputError, match="fg"):
        silhouette_counts(*polygons_to_hulls([np.eye(2)]), np.zeros(5))
    with pytest.raises(InputError, match="finite"):
        rasterize(*polygons_to_hulls([np.array([[0.0, 0.0], [5.0, np.nan], [0.0, 5.0]])]), W, H)
    huge = np.array([[-1e300, -1e300], [1e300, -1e300], [1e300, 1e300], [-1e300, 1e300]])
    assert rasterize(*polygons_to_hulls([huge]), W, H).all()     # clamped, covers the image


# ----------------------------------------------------------------------------------------------
# outlines
# ----------------------------------------------------------------------------------------------

def test_ellipse_table_preserves_area():
    for M in (4, 6, 8, 12):
        c, s = ellipse_table(M)
        assert shoelace(np.stack([c, s], axis=1)) == pytest.approx(np.pi, rel=1e-12)
    with pytest.raises(InputError):
        ellipse_table(2)


def _body_cones(seed, P=6):
    rng = np.random.default_rng(seed)
    body = body_from_lengths()
    poses = np.tile(rest_pose(), (P, 1))
    poses[:, 6:] += rng.normal(0, 0.4, (P, 34))
    poses[:, 3] += rng.uniform(-np.pi, np.pi, P)
    return pose_cones(poses, body), body


@pytest.mark.parametrize("distorted", [False, True])
def test_outlines_are_hulls_of_projected_samples(distorted):
    cones, body = _body_cones(1)
    rng = np.random.default_rng(2)
    for az in (0.3, 1.9, 3.5):
        cam = look_at("c", (4000 * np.cos(az), 4000 * np.sin(az), 1500), (0, 0, 900)).scaled(0.5)
        if distorted:
            cam = replace(cam, kc=rng.normal(0, [0.1, 0.05, 0.002, 0.002, 0.01]), alpha=0.005)
        for M in (6, 8):
            o = cone_outlines(cones, body.radii, cam, M)
            uv, z = naive.cone_points(cones, body.radii, cam, M)
            assert np.all(z > NEAR_PLANE_MM)
            for p in range(cones.shape[0]):
                for s in range(15):
                    poly = o.polygon(p, s)
                    ref = ConvexHull(uv[p, s])
                    np.testing.assert_allclose(shoelace(poly), ref.volume, rtol=1e-9)
                    # every vertex is a projected sample; every scipy hull vertex is in the outline
                    d = np.abs(poly[:, None, :] - uv[p, s][None, ref.vertices, :]).max(axis=2)
                    assert d.min(axis=0).max() < 1e-7
                    ends = o.ends[p, s, :o.nverts[p, s]]
                    assert set(ends.tolist()) <= {0, 1}
                    # long sides: hull edges joining the two ends, longest first
                    for q in range(o.nsides[p, s]):
                        a, b = o.sides[p, s, q]
                        ia = np.argmin(np.abs(poly - a).sum(1))
                        ib = np.argmin(np.abs(poly - b).sum(1))
                        assert (ib - ia) % len(poly) == 1 and ends[ia] != ends[ib]
                    if o.nsides[p, s] == 2:
                        L = np.linalg.norm(o.sides[p, s, :, 1] - o.sides[p, s, :, 0], axis=1)
                        assert L[0] >= L[1]


def test_fast_two_polygon_hull_equals_monotone_chain_on_adversarial_inputs():
    rng = np.random.default_rng(3)
    for trial in range(400):
        M = int(rng.integers(4, 13))
        t = np.linspace(0, 2 * np.pi, M, endpoint=False) + rng.uniform(0, 1)
        ca, cb = rng.normal(0, [40, 40], (2, 2))
        if trial % 4 == 0:
            cb = ca + rng.normal(0, 0.5, 2)          # nearly concentric: crossing outlines
        A = ca + np.stack([rng.uniform(0.5, 30) * np.cos(t), rng.uniform(0.5, 30) * np.sin(t)], 1)
        B = cb + np.stack([rng.uniform(0, 30) * np.cos(t), rng.uniform(0, 30) * np.sin(t)], 1)
        if trial % 2:
            B = B[::-1]                               # opposite orientation
        pts = np.concatenate([A, B])
        px, py = np.ascontiguousarray(pts[:, 0]), np.ascontiguousarray(pts[:, 1])
        order = np.empty(2 * M, dtype=np.int64)
        h1 = np.empty((2, 2 * M + 1))
        h2 = np.empty((2, 2 * M + 1))
        i1 = np.empty(2 * M + 1, dtype=np.int64)
        i2 = np.empty(2 * M + 1, dtype=np.int64)
        n1 = convex_hull(px, py, 2 * M, order, h1[0], h1[1], i1, 0)
        n2 = two_polygon_hull(px, py, M, order, h2[0], h2[1], i2, 0, bool(trial % 3 == 0))
        a1 = shoelace(h1[:, :n1].T)
        assert shoelace(h2[:, :n2].T) == pytest.approx(a1, rel=1e-9, abs=1e-9)
        assert set(i1[:n1].tolist()) <= set(i2[:n2].tolist())
        if n1 >= 3:
            np.testing.assert_allclose(a1, ConvexHull(pts).volume, rtol=1e-9)


def test_split_hull_bridges_are_the_long_sides():
    # fast-path outlines report n_A (arc of A, then arc of B): their two bridges, as bridge_sides
    # gives them, are exactly what long_sides finds by scanning the end labels
    rng = np.random.default_rng(5)
    fast = 0
    for trial in range(300):
        M = int(rng.integers(3, 13))
        t = np.linspace(0, 2 * np.pi, M, endpoint=False) + rng.uniform(0, 1)
        ca, cb = rng.normal(0, [40, 40], (2, 2))
        A = ca + np.stack([rng.uniform(0.5, 30) * np.cos(t), rng.uniform(0.05, 30) * np.sin(t)], 1)
        B = cb + np.stack([rng.uniform(0.5, 30) * np.cos(t), rng.uniform(0.05, 30) * np.sin(t)], 1)
        if trial % 2:
            B = B[::-1]
        pts = np.concatenate([A, B])
        px, py = np.ascontiguousarray(pts[:, 0]), np.ascontiguousarray(pts[:, 1])
        order = np.empty(2 * M, dtype=np.int64)
        hx = np.empty(2 * M + 1)
        hy = np.empty(2 * M + 1)
        hidx = np.empty(2 * M + 1, dtype=np.int64)
        n, nA = split_hull(px, py, M, order, hx, hy, hidx, 0, bool(trial % 3 == 0))
        assert n == two_polygon_hull(px, py, M, order, hx.copy(), hy.copy(), hidx.copy(), 0, bool(trial % 3 == 0))
        if nA < 0:
            continue
        fast += 1
        assert 1 <= nA < n and (hidx[:nA] < M).all() and (hidx[nA:n] >= M).all()
        s1 = np.full((2, 4), np.nan)
        s2 = np.full((2, 4), np.nan)
        assert bridge_sides(hx, hy, 0, n, nA, s1) == long_sides(hx, hy, hidx, 0, n, M, s2) == 2
        np.testing.assert_array_equal(s1, s2)
    assert fast > 150


def test_cone_behind_camera_has_no_outline():
    cones, body = _body_cones(4, P=2)
    cam = look_at("c", (0, -4000, 900), (0, 0, 900))
    inside = replace(cam, T=cam.R @ -np.array([0.0, 0.0, 900.0]))   # camera centre inside the body
    o = cone_outlines(cones, body.radii, inside, 8)
    assert (o.nverts == -1).any()
    assert np.isnan(o.hulls[o.nverts == -1]).all()
