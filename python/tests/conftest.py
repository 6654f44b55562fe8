"""Shared helpers of the Python tests: paths, a tiny PLY reader, brute-force references."""

import os
import pathlib

import numpy as np
import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
BUNNY = REPO / "scenes" / "bunny.ply"
CLI = REPO / "build" / "tools" / "hlbvh"


def read_ply(path):
    """Binary little-endian PLY with float32 x, y, z vertices and a uchar-count int32/uint32
    index list per face (the shipped scenes). Returns (vertices (N, 3) float32, faces (M, 3) int32)."""
    data = pathlib.Path(path).read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    assert header[0] == "ply" and "binary_little_endian" in header[1], path
    nv = nf = 0
    for line in header:
        parts = line.split()
        if parts[:2] == ["element", "vertex"]:
            nv = int(parts[2])
        elif parts[:2] == ["element", "face"]:
            nf = int(parts[2])
    vertices = np.frombuffer(data, dtype="<f4", count=nv * 3, offset=end).reshape(nv, 3)
    face_dtype = np.dtype([("n", "u1"), ("i", "<i4", (3,))])
    faces = np.frombuffer(data, dtype=face_dtype, count=nf, offset=end + nv * 12)
    assert (faces["n"] == 3).all(), "triangles only"
    return np.ascontiguousarray(vertices), np.ascontiguousarray(faces["i"])


@pytest.fixture(scope="session")
def bunny():
    return read_ply(BUNNY)


def triangles_of(vertices, faces):
    v = np.asarray(vertices, dtype=np.float64)
    if faces is None:
        return v.reshape(-1, 3, 3)
    return v[np.asarray(faces, dtype=np.int64)]


def brute_ray_cast(tris, origins, dirs, t_min=0.0, t_max=np.inf, eps=1e-7):
    """Möller–Trumbore in float64 over every (ray, triangle) pair.

    Returns (t, prim, checkable): the closest clear hit per ray (inf / -1 for none) and a mask of
    the rays whose answer is robust: no triangle within `eps` (barycentric or t) of its boundary,
    and no second hit whose t ties with the closest."""
    o = np.asarray(origins, np.float64)[:, None, :]
    d = np.asarray(dirs, np.float64)[:, None, :]
    v0, v1, v2 = tris[None, :, 0], tris[None, :, 1], tris[None, :, 2]
    e1, e2 = v1 - v0, v2 - v0
    p = np.cross(d, e2)
    det = np.einsum("rtk,rtk->rt", np.broadcast_to(e1, p.shape), p)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = o - v0
        u = np.einsum("rtk,rtk->rt", s, p) * inv
        q = np.cross(s, np.broadcast_to(e1, s.shape))
        v = np.einsum("rtk,rtk->rt", np.broadcast_to(d, q.shape), q) * inv
        t = np.einsum("rtk,rtk->rt", np.broadcast_to(e2, q.shape), q) * inv
    t_min = np.broadcast_to(np.asarray(t_min, np.float64), (o.shape[0],))[:, None]
    t_max = np.broadcast_to(np.asarray(t_max, np.float64), (o.shape[0],))[:, None]
    with np.errstate(invalid="ignore"):
        scale = np.abs(det) > 1e-12
        w = 1.0 - u - v
        clear_hit = scale & (u > eps) & (v > eps) & (w > eps) & (t > t_min + eps) & (t < t_max - eps)
        clear_miss = ~scale | (u < -eps) | (v < -eps) | (w < -eps) | (t < t_min - eps) | (t > t_max + eps)
        checkable = (clear_hit | clear_miss).all(axis=1)
        tt = np.where(clear_hit, t, np.inf)
        prim = np.where(np.isfinite(tt).any(axis=1), np.argmin(tt, axis=1), -1)
        best = tt.min(axis=1)
        # A second hit at (almost) the same t: either prim is fine, so compare t only.
        second = np.sort(tt, axis=1)[:, 1] if tt.shape[1] > 1 else np.full(len(best), np.inf)
        tied = np.isfinite(best) & (second - best <= 1e-5 * np.maximum(1.0, np.abs(best)))
    return best, prim, checkable, tied


def closest_on_triangles(p, tris):
    """Closest point of each triangle to point p, in float64 (degenerate triangles too): the
    projection onto the plane when it falls inside, else the closest point of the three edges."""
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]

    def on_segment(x, y):
        d = y - x
        dd = (d * d).sum(1)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(dd > 0, ((p - x) * d).sum(1) / dd, 0.0)
        return x + np.clip(t, 0.0, 1.0)[:, None] * d

    cands = [on_segment(a, b), on_segment(b, c), on_segment(c, a)]
    n = np.cross(b - a, c - a)
    nn = (n * n).sum(1)
    with np.errstate(divide="ignore", invalid="ignore"):
        q = p - (((p - a) * n).sum(1) / nn)[:, None] * n
        # inside when q is on the inner side of every edge
        inside = nn > 1e-30
        for x, y in [(a, b), (b, c), (c, a)]:
            inside &= (np.cross(y - x, q - x) * n).sum(1) >= 0
    cands.append(np.where(inside[:, None], q, np.inf))
    cands = np.stack(cands)  # (4, M, 3)
    d = np.linalg.norm(cands - p, axis=2)
    return cands[np.argmin(d, axis=0), np.arange(len(a))]


def random_mesh(rng, n_tris, soup=False, spread=1.0, distinct=False):
    """A random indexed mesh (shared vertices) or soup in [0, spread]^3, float32. With
    `distinct`, no face repeats a vertex index (else some triangles are degenerate)."""
    if soup:
        return (rng.random((3 * n_tris, 3)) * spread).astype(np.float32), None
    nv = max(3, n_tris)
    v = (rng.random((nv, 3)) * spread).astype(np.float32)
    if distinct:
        f = np.array([rng.choice(nv, 3, replace=False) for _ in range(n_tris)], dtype=np.int32).reshape(-1, 3)
    else:
        f = rng.integers(0, nv, size=(n_tris, 3)).astype(np.int32)
    return v, f


def nodes_bytes(bvh):
    return np.ascontiguousarray(bvh.nodes).tobytes()


def have_cli():
    return CLI.exists() and os.access(CLI, os.X_OK)
