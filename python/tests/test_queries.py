"""Queries against numpy brute force, on hypothesis-generated meshes."""

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hlbvh
from conftest import brute_ray_cast, closest_on_triangles, random_mesh, triangles_of

# database=None: no .hypothesis folder in the work tree (a failure prints its example). Under CI
# the examples are derandomized, so a run is repeatable; HLBVH_HYPOTHESIS_EXAMPLES explores more.
SETTINGS = settings(max_examples=int(os.environ.get("HLBVH_HYPOTHESIS_EXAMPLES", "40")), deadline=None,
                    database=None, derandomize=bool(os.environ.get("CI")),
                    suppress_health_check=[HealthCheck.too_slow])


@st.composite
def meshes(draw, distinct=False):
    seed = draw(st.integers(0, 2**32 - 1))
    n = draw(st.integers(1, 120))
    soup = draw(st.booleans())
    spread = draw(st.sampled_from([1.0, 1e-3, 1e3]))
    rng = np.random.default_rng(seed)
    v, f = random_mesh(rng, n, soup=soup, spread=spread, distinct=distinct)
    if draw(st.booleans()):  # clustered: many triangles in a small corner, a few far away
        v = v.copy()
        v[: len(v) // 2] *= np.float32(0.01)
    return v, f, spread, rng


@st.composite
def build_options(draw):
    return {
        "max_leaf_size": draw(st.sampled_from([1, 2, 4, 8, 32])),
        "morton_bits": draw(st.sampled_from([30, 63])),
        "cluster_bits": draw(st.sampled_from([0, 6, 15, 18])),
        "sah_bins": draw(st.sampled_from([2, 16, 64])),
    }


def rays_for(rng, n, spread):
    origins = ((rng.random((n, 3)) * 3 - 1) * spread).astype(np.float32)
    targets = (rng.random((n, 3)) * spread).astype(np.float32)
    return origins, (targets - origins).astype(np.float32)


@SETTINGS
@given(meshes(), build_options())
def test_random_meshes_validate(mesh, options):
    v, f, _, _ = mesh
    bvh = hlbvh.build(v, f, **options)
    bvh.validate()
    assert bvh.max_leaf_size == options["max_leaf_size"]
    assert len(bvh.prim_order) == (len(f) if f is not None else len(v) // 3)


@SETTINGS
@given(meshes(), build_options())
def test_ray_cast_equals_brute_force(mesh, options):
    v, f, spread, rng = mesh
    bvh = hlbvh.build(v, f, **options)
    origins, dirs = rays_for(rng, 64, spread)
    t_max = np.where(rng.random(64) < 0.2, np.float32(0.5), np.float32(np.inf)).astype(np.float32)
    hits = bvh.ray_cast(origins, dirs, t_max=t_max)
    tris = triangles_of(v, f)
    t_ref, prim_ref, ok, tied = brute_ray_cast(tris, origins, dirs, 0.0, t_max)
    assert ok.sum() > 0
    for i in np.flatnonzero(ok):
        if np.isinf(t_ref[i]):
            assert hits.prim[i] == -1 and np.isinf(hits.t[i]), i
            assert hits.u[i] == 0 and hits.v[i] == 0
        else:
            assert hits.prim[i] >= 0, i
            assert np.isclose(hits.t[i], t_ref[i], rtol=1e-4, atol=1e-6 * spread), (i, hits.t[i], t_ref[i])
            if not tied[i]:
                assert hits.prim[i] == prim_ref[i], i
    # the hit point is where the barycentrics say
    hit = np.flatnonzero(hits.prim >= 0)
    if len(hit):
        tri = tris[hits.prim[hit]]
        u, w = hits.u[hit, None].astype(np.float64), hits.v[hit, None].astype(np.float64)
        p_bary = (1 - u - w) * tri[:, 0] + u * tri[:, 1] + w * tri[:, 2]
        p_ray = origins[hit].astype(np.float64) + hits.t[hit, None] * dirs[hit].astype(np.float64)
        assert np.allclose(p_bary, p_ray, atol=1e-3 * spread)
    # occluded agrees with ray_cast on the robust rays
    occ = bvh.occluded(origins, dirs, t_max=t_max)
    assert occ.dtype == np.bool_
    assert (occ[ok] == np.isfinite(t_ref[ok])).all()
    assert (occ == (hits.prim >= 0)).all()


@SETTINGS
@given(meshes(distinct=True))
def test_closest_point_equals_brute_force(mesh):
    v, f, spread, rng = mesh
    bvh = hlbvh.build(v, f)
    points = ((rng.random((24, 3)) * 3 - 1) * spread).astype(np.float32)
    res = bvh.closest_point(points)
    tris = triangles_of(v, f)
    for i, p in enumerate(points.astype(np.float64)):
        q = closest_on_triangles(p, tris)
        d = np.linalg.norm(q - p, axis=1)
        assert np.isclose(res.distance[i], d.min(), rtol=1e-4, atol=1e-6 * spread), (i, res.distance[i], d.min())
        # the reported triangle is at the reported distance and holds the point
        assert np.isclose(d[res.prim[i]], res.distance[i], rtol=1e-4, atol=1e-6 * spread)
        assert np.allclose(res.point[i], q[res.prim[i]], atol=1e-4 * spread)
    # max_dist cuts off
    near = bvh.closest_point(points, max_dist=float(np.median(res.distance)))
    far = near.prim == -1
    assert (near.distance[far] == np.inf).all() and np.isnan(near.point[far]).all()
    assert (near.prim[~far] == res.prim[~far]).all()


def test_closest_point_degenerate_triangle():
    v = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0]], np.float32)
    p = np.array([[0.5, 0.0, 1.0]], np.float32)  # closest to the middle of the segment v0-v1
    for tri in ([0, 0, 1], [0, 1, 1], [1, 0, 0]):
        bvh = hlbvh.build(v, np.array([tri], np.int32))
        r = bvh.closest_point(p)
        assert np.isclose(r.distance[0], 1.0), (tri, r.distance[0])


@SETTINGS
@given(meshes())
def test_overlaps_equal_brute_force(mesh):
    v, f, spread, rng = mesh
    bvh = hlbvh.build(v, f)
    tris = triangles_of(v, f).astype(np.float32)
    tlo, thi = tris.min(axis=1), tris.max(axis=1)
    qlo = (rng.random((16, 3)) * spread).astype(np.float32)
    qhi = qlo + (rng.random((16, 3)) * 0.3 * spread).astype(np.float32)
    res = bvh.overlaps(qlo, qhi)
    assert len(res.offsets) == 17 and res.offsets[0] == 0
    for q in range(16):
        expect = np.flatnonzero(((tlo <= qhi[q]) & (thi >= qlo[q])).all(axis=1))
        assert res.prims[res.offsets[q]:res.offsets[q + 1]].tolist() == expect.tolist()


def test_box_tree_overlaps():
    rng = np.random.default_rng(11)
    lo = rng.random((200, 3)).astype(np.float32)
    hi = lo + np.float32(0.05)
    bvh = hlbvh.build_boxes(lo, hi)
    qlo = rng.random((10, 3)).astype(np.float32)
    qhi = qlo + np.float32(0.2)
    res = bvh.overlaps(qlo, qhi)
    for q in range(10):
        expect = np.flatnonzero(((lo <= qhi[q]) & (hi >= qlo[q])).all(axis=1))
        assert res.prims[res.offsets[q]:res.offsets[q + 1]].tolist() == expect.tolist()


def test_query_arguments():
    v, f = random_mesh(np.random.default_rng(2), 50)
    bvh = hlbvh.build(v, f)
    o, d = np.zeros((5, 3)), np.ones((5, 3))
    # per-ray and scalar limits, float64 inputs, lists
    a = bvh.ray_cast(o, d, 0.0, np.full(5, np.inf))
    b = bvh.ray_cast(o.tolist(), d.tolist())
    assert np.array_equal(a.t, b.t) and np.array_equal(a.prim, b.prim)
    assert isinstance(a, hlbvh.RayHits) and a.t.dtype == np.float32 and a.prim.dtype == np.int64
    t, prim, u, w = a  # a plain tuple too
    # t_max before every hit: all misses
    m = bvh.ray_cast(o, d, t_max=0.0)
    assert (m.prim == -1).all() and np.isinf(m.t).all()
    # NaN rays miss
    nan = bvh.ray_cast(np.full((2, 3), np.nan), d[:2])
    assert (nan.prim == -1).all()
    # empty batches
    e = bvh.ray_cast(np.zeros((0, 3)), np.zeros((0, 3)))
    assert e.t.shape == (0,)
    assert bvh.occluded(np.zeros((0, 3)), np.zeros((0, 3))).shape == (0,)
    assert bvh.closest_point(np.zeros((0, 3))).point.shape == (0, 3)
    with pytest.raises(ValueError, match="origins and dirs"):
        bvh.ray_cast(o, d[:3])
    with pytest.raises(ValueError, match=r"t_max must be a number or have shape \(5,\)"):
        bvh.ray_cast(o, d, t_max=np.ones(4))
    # numbers that are not floats: a TypeError naming the argument, not a bare std::bad_cast
    with pytest.raises(TypeError, match="t_max must be a real number"):
        bvh.ray_cast(o, d, t_max=10**400)
    with pytest.raises(TypeError, match="t_min must be a real number"):
        bvh.ray_cast(o, d, t_min=np.array(2 + 1j))
    with pytest.raises(ValueError, match="origins must have shape"):
        bvh.ray_cast(o[:, :2], d)
    with pytest.raises(hlbvh.InvalidInput):
        bvh.closest_point(o, max_dist=-1.0)
    with pytest.raises(hlbvh.InvalidInput, match="triangles"):
        bvh.ray_cast(o, d, vertices=v, faces=f[:10])  # another mesh than the tree's
    for threads in (-1, 4097, 70000):  # 70000 crashed inside oneTBB's arena
        with pytest.raises(hlbvh.InvalidOption, match="threads"):
            bvh.ray_cast(o, d, threads=threads)
        with pytest.raises(hlbvh.InvalidOption, match="threads"):
            bvh.closest_point(o, threads=threads)
    assert np.array_equal(bvh.ray_cast(o, d, threads=1).t, a.t)


def test_empty_tree_queries():
    bvh = hlbvh.build(np.zeros((0, 3), np.float32))
    r = bvh.ray_cast(np.zeros((3, 3)), np.ones((3, 3)))
    assert (r.prim == -1).all()
    assert not bvh.occluded(np.zeros((3, 3)), np.ones((3, 3))).any()
    assert (bvh.closest_point(np.zeros((2, 3))).prim == -1).all()


def test_bunny_rays(bunny):
    v, f = bunny
    bvh = hlbvh.build(v, f)
    rng = np.random.default_rng(0)
    lo, hi = v.min(0), v.max(0)
    c = (lo + hi) / 2
    origins = (c + (rng.random((2000, 3)) - 0.5) * 4 * (hi - lo)).astype(np.float32)
    dirs = (c + (rng.random((2000, 3)) - 0.5) * 0.5 * (hi - lo) - origins).astype(np.float32)
    hits = bvh.ray_cast(origins, dirs)
    assert (hits.prim >= 0).mean() > 0.3
    sample = rng.choice(2000, 200, replace=False)
    t_ref, prim_ref, ok, tied = brute_ray_cast(triangles_of(v, f), origins[sample], dirs[sample])
    for j, i in enumerate(sample):
        if ok[j]:
            assert (hits.prim[i] == -1) == np.isinf(t_ref[j])
            if np.isfinite(t_ref[j]):
                assert np.isclose(hits.t[i], t_ref[j], rtol=1e-4)
                assert tied[j] or hits.prim[i] == prim_ref[j]


def test_queries_from_several_threads(bunny):
    from concurrent.futures import ThreadPoolExecutor

    v, f = bunny
    bvh = hlbvh.build(v, f)
    rng = np.random.default_rng(9)
    batches = [rays_for(rng, 5000, 1.0) for _ in range(8)]
    serial = [bvh.ray_cast(o, d).prim for o, d in batches]
    with ThreadPoolExecutor(4) as pool:
        parallel = list(pool.map(lambda od: bvh.ray_cast(*od, threads=1).prim, batches))
        # a refit to the same vertices in between changes nothing
        pool.submit(bvh.refit, v.copy()).result()
        again = list(pool.map(lambda od: bvh.ray_cast(*od).prim, batches))
    for a, b, c in zip(serial, parallel, again):
        assert np.array_equal(a, b) and np.array_equal(a, c)
