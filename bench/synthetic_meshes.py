#!/usr/bin/env python3
"""Writes five synthetic PLY meshes for quality checks away from the shared meshes:
terrain (an evenly tessellated height field), sphere (a noisy UV sphere with slivers at the
poles), soup (triangles of log-uniform sizes over four decades), city (boxes of many sizes
among small debris) and noisy_terrain (1.28M triangles of a height field whose noise is three
times its vertex spacing: triangles much longer in height than across, docs/PERFORMANCE.md
change 60). Usage: python3 bench/synthetic_meshes.py OUT_DIR  (needs numpy)."""
import pathlib
import sys

import numpy as np


def write_ply(path, vertices, faces):
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(vertices)}\n"
              "property float x\nproperty float y\nproperty float z\n"
              f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
    rec = np.zeros(len(faces), dtype=[("n", "u1"), ("i", "<i4", 3)])
    rec["n"] = 3
    rec["i"] = faces
    with open(path, "wb") as f:
        f.write(header.encode())
        f.write(np.asarray(vertices, dtype="<f4").tobytes())
        f.write(rec.tobytes())


def grid_faces(rows, cols, wrap=False):
    idx = np.arange(rows * cols).reshape(rows, cols)
    right = np.roll(idx, -1, 1) if wrap else idx[:, 1:]
    left = idx if wrap else idx[:, :-1]
    a, b, c, d = left[:-1].ravel(), right[:-1].ravel(), left[1:].ravel(), right[1:].ravel()
    return np.concatenate([np.stack([a, b, c], 1), np.stack([b, d, c], 1)])


def main(out):
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(5)

    n = 300
    x, y = np.meshgrid(np.linspace(0, 100, n), np.linspace(0, 100, n))
    z = 5 * np.sin(x / 7) * np.cos(y / 11) + rng.normal(0, 0.3, x.shape)
    write_ply(out / "terrain.ply", np.stack([x.ravel(), y.ravel(), z.ravel()], 1), grid_faces(n, n))

    nu, nv = 400, 200
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, nu, endpoint=False), np.linspace(0.01, np.pi - 0.01, nv))
    r = 1 + 0.02 * rng.normal(size=u.shape)
    verts = np.stack([(r * np.sin(v) * np.cos(u)).ravel(), (r * np.sin(v) * np.sin(u)).ravel(),
                      (r * np.cos(v)).ravel()], 1)
    write_ply(out / "sphere.ply", verts, grid_faces(nv, nu, wrap=True))

    m = 150000
    centres = rng.uniform(0, 100, (m, 3))
    sizes = 10 ** rng.uniform(-2, 1.3, m)
    verts = (centres[:, None, :] + rng.normal(size=(m, 3, 3)) * sizes[:, None, None]).reshape(-1, 3)
    write_ply(out / "soup.ply", verts, np.arange(3 * m).reshape(m, 3))

    box_faces = [(0, 1, 2), (0, 2, 3), (4, 5, 6), (4, 6, 7), (0, 1, 5), (0, 5, 4), (1, 2, 6), (1, 6, 5),
                 (2, 3, 7), (2, 7, 6), (3, 0, 4), (3, 4, 7)]
    tris = []
    for _ in range(3000):
        lo = rng.uniform(0, 1000, 3)
        lo[2] = 0
        size = rng.uniform(5, 60, 3)
        size[2] = rng.uniform(10, 200)
        hi = lo + size
        corners = np.array([[lo[0], lo[1], lo[2]], [hi[0], lo[1], lo[2]], [hi[0], hi[1], lo[2]], [lo[0], hi[1], lo[2]],
                            [lo[0], lo[1], hi[2]], [hi[0], lo[1], hi[2]], [hi[0], hi[1], hi[2]], [lo[0], hi[1], hi[2]]])
        tris.extend(corners[list(f)] for f in box_faces)
    k = 120000
    centres = rng.uniform(0, 1000, (k, 3))
    centres[:, 2] = rng.uniform(0, 5, k)
    debris = centres[:, None, :] + rng.normal(size=(k, 3, 3)) * 0.5
    verts = np.concatenate([np.array(tris).reshape(-1, 3), debris.reshape(-1, 3)])
    write_ply(out / "city.ply", verts, np.arange(len(verts)).reshape(-1, 3))

    noise = np.random.default_rng(1)
    n = 801
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    h = 0.05 * np.sin(6 * x) * np.cos(5 * y) + noise.normal(0, 3.0 / (n - 1), (n, n))
    write_ply(out / "noisy_terrain.ply", np.stack([x.ravel(), h.ravel(), y.ravel()], 1), grid_faces(n, n))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
