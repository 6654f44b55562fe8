#!/usr/bin/env python3
"""Build and ray-query times of hlbvh against warp-lang (wp.Mesh on the CPU device) and trimesh's
Embree ray engine (embreex), on the same meshes and rays, in one run.

    pip install . warp-lang trimesh embreex
    python python/bench.py [MESH.ply ...] [--rays N] [--repeat N] [--threads N]

Meshes: the arguments, else ../shared/meshes/*.ply next to the repository when present, else
scenes/bunny.ply. Rays: from points on a sphere around the mesh's box towards random points in
the box (a mix of hits and misses), the same for every library. Times are medians of --repeat
runs after one warm-up; builds are timed from arrays already in each library's format to a tree
ready for queries. Prints a Markdown table; ratios > 1 mean hlbvh is faster.

Threads: hlbvh uses all cores (and --threads 1 is shown too); warp's CPU kernels run on one
thread; trimesh's embreex calls Embree's single-ray API from one thread, while Embree's own BVH
build uses its TBB threads.
"""

import argparse
import glob
import os
import pathlib
import statistics
import sys
import time

import numpy as np

# python/ holds the package's sources (without the built module): import the installed package.
_HERE = pathlib.Path(__file__).resolve().parent
sys.path = [p for p in sys.path if pathlib.Path(p or ".").resolve() != _HERE]

import hlbvh  # noqa: E402

REPO = _HERE.parent


def read_ply(path):
    """Binary little-endian PLY: float32 x, y, z vertices, faces as a uchar count and int32 / uint32
    indices, triangles only (the shipped and shared meshes). Else trimesh.load."""
    data = pathlib.Path(path).read_bytes()
    try:
        end = data.index(b"end_header\n") + len(b"end_header\n")
        header = data[:end].decode("ascii").split("\n")
        assert header[0].strip() == "ply" and "binary_little_endian" in header[1]
        nv = nf = 0
        for line in header:
            parts = line.split()
            if parts[:2] == ["element", "vertex"]:
                nv = int(parts[2])
            elif parts[:2] == ["element", "face"]:
                nf = int(parts[2])
        props = [l.split()[-1] for l in header if l.startswith("property") and "list" not in l]
        assert props[:3] == ["x", "y", "z"] and len(props) == 3
        v = np.frombuffer(data, "<f4", nv * 3, end).reshape(nv, 3)
        faces = np.frombuffer(data, np.dtype([("n", "u1"), ("i", "<i4", (3,))]), nf, end + 12 * nv)
        assert (faces["n"] == 3).all()
        return np.ascontiguousarray(v), np.ascontiguousarray(faces["i"])
    except (AssertionError, ValueError):
        import trimesh

        m = trimesh.load(path, force="mesh", process=False)
        return np.ascontiguousarray(m.vertices, np.float32), np.ascontiguousarray(m.faces, np.int32)


def make_rays(v, n, seed=0):
    rng = np.random.default_rng(seed)
    lo, hi = v.min(0).astype(np.float64), v.max(0).astype(np.float64)
    c, r = (lo + hi) / 2, np.linalg.norm(hi - lo) / 2
    d = rng.normal(size=(n, 3))
    origins = c + 1.5 * r * d / np.linalg.norm(d, axis=1, keepdims=True)
    targets = lo + rng.random((n, 3)) * (hi - lo)
    dirs = targets - origins
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    return origins.astype(np.float32), dirs.astype(np.float32)


def median_time(fn, repeat):
    fn()  # warm-up (kernel compilation, caches)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), fn()


# ---- the libraries ------------------------------------------------------------------------------


def bench_hlbvh(v, f, origins, dirs, repeat, threads):
    build_s, bvh = median_time(lambda: hlbvh.build(v, f, backend="cpu", threads=threads), repeat)
    ray_s, hits = median_time(lambda: bvh.ray_cast(origins, dirs, threads=threads), repeat)
    occ_s, _ = median_time(lambda: bvh.occluded(origins, dirs, threads=threads), repeat)
    return {"build": build_s, "rays": ray_s, "occluded": occ_s, "prim": hits.prim, "t": hits.t,
            "sah": bvh.sah_cost(), "build_ms_stats": bvh.stats["build_ms"]}


def bench_warp(v, f, origins, dirs, repeat):
    import warp as wp

    wp.config.quiet = True
    wp.init()
    device = "cpu"

    @wp.kernel
    def cast(mesh: wp.uint64, o: wp.array(dtype=wp.vec3), d: wp.array(dtype=wp.vec3),
             t_out: wp.array(dtype=float), f_out: wp.array(dtype=int)):
        i = wp.tid()
        q = wp.mesh_query_ray(mesh, o[i], d[i], 1.0e30)
        if q.result:
            t_out[i] = q.t
            f_out[i] = q.face
        else:
            t_out[i] = wp.inf
            f_out[i] = -1

    points = wp.array(v, dtype=wp.vec3, device=device)
    indices = wp.array(f.astype(np.int32).ravel(), dtype=int, device=device)
    meshes = []

    def build():
        m = wp.Mesh(points=points, indices=indices)
        wp.synchronize()
        meshes.append(m)  # keep alive while queried
        return m

    build_s, mesh = median_time(build, repeat)
    n = len(origins)
    o = wp.array(origins, dtype=wp.vec3, device=device)
    d = wp.array(dirs, dtype=wp.vec3, device=device)
    t_out = wp.zeros(n, dtype=float, device=device)
    f_out = wp.zeros(n, dtype=int, device=device)

    def rays():
        wp.launch(cast, dim=n, inputs=[mesh.id, o, d, t_out, f_out], device=device)
        wp.synchronize()

    ray_s, _ = median_time(rays, repeat)
    return {"build": build_s, "rays": ray_s, "prim": f_out.numpy(), "t": t_out.numpy()}


def bench_embree(v, f, origins, dirs, repeat):
    import trimesh
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    mesh = trimesh.Trimesh(vertices=v, faces=f, process=False, validate=False)

    def build():
        r = RayMeshIntersector(mesh)
        r._scene  # the Embree scene (BVH) is built on first use
        return r

    build_s, r = median_time(build, repeat)
    ray_s, prim = median_time(lambda: r.intersects_first(origins, dirs), repeat)
    occ_s, _ = median_time(lambda: r.intersects_any(origins, dirs), repeat)
    return {"build": build_s, "rays": ray_s, "occluded": occ_s, "prim": np.asarray(prim)}


# ---- the run ------------------------------------------------------------------------------------


def agreement(a, b):
    """Fraction of rays on which two libraries agree about hit / miss (prim ids can differ on ties)."""
    return float(((np.asarray(a) >= 0) == (np.asarray(b) >= 0)).mean())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("meshes", nargs="*")
    ap.add_argument("--rays", type=int, default=200_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--threads", type=int, default=0, help="hlbvh threads (0: all cores)")
    ap.add_argument("--skip", action="append", default=[], choices=["warp", "embree"])
    args = ap.parse_args(argv)

    paths = args.meshes
    if not paths:
        paths = sorted(glob.glob(str(REPO.parent / "shared" / "meshes" / "*.ply")))
        paths = paths or [str(REPO / "scenes" / "bunny.ply")]

    others = {}
    if "warp" not in args.skip:
        try:
            import warp  # noqa: F401

            others["warp"] = bench_warp
        except ImportError:
            print("warp-lang not installed: skipped", file=sys.stderr)
    if "embree" not in args.skip:
        try:
            import embreex  # noqa: F401
            import trimesh  # noqa: F401

            others["embree"] = bench_embree
        except ImportError:
            print("trimesh / embreex not installed: skipped", file=sys.stderr)

    rows = []
    for path in paths:
        v, f = read_ply(path)
        origins, dirs = make_rays(v, args.rays)
        name = os.path.basename(path)
        print(f"{name}: {len(f):,} triangles, {args.rays:,} rays ...", file=sys.stderr)
        ours = bench_hlbvh(v, f, origins, dirs, args.repeat, args.threads)
        ours1 = bench_hlbvh(v, f, origins, dirs, args.repeat, 1)
        res = {k: fn(v, f, origins, dirs, args.repeat) for k, fn in others.items()}
        rows.append((name, len(f), ours, ours1, res))

    n = args.rays
    cores = os.cpu_count()
    print(f"\nhlbvh {hlbvh.__version__}, {cores} cores; {n:,} rays per mesh; median of {args.repeat} runs.\n")
    print("Build (ms):\n")
    hdr = "| mesh | triangles | hlbvh | hlbvh 1 thread |"
    sep = "|---|---:|---:|---:|"
    for k in others:
        hdr += f" {k} | {k} / hlbvh |"
        sep += "---:|---:|"
    print(hdr)
    print(sep)
    for name, tris, ours, ours1, res in rows:
        line = f"| {name} | {tris:,} | {ours['build'] * 1e3:.1f} | {ours1['build'] * 1e3:.1f} |"
        for k in others:
            line += f" {res[k]['build'] * 1e3:.1f} | {res[k]['build'] / ours['build']:.2f}x |"
        print(line)
    print("\nClosest-hit rays (Mrays/s; ratio = their time / hlbvh's time, 1 thread each for warp):\n")
    hdr = "| mesh | hlbvh | hlbvh 1 thread | hlbvh occluded |"
    sep = "|---|---:|---:|---:|"
    for k in others:
        hdr += f" {k} | {k} / hlbvh | {k} / hlbvh 1 thread |"
        sep += "---:|---:|---:|"
        if k == "embree":
            hdr += " embree any-hit |"
            sep += "---:|"
    hdr += " hit/miss agreement |"
    sep += "---|"
    print(hdr)
    print(sep)
    for name, tris, ours, ours1, res in rows:
        line = (f"| {name} | {n / ours['rays'] / 1e6:.2f} | {n / ours1['rays'] / 1e6:.2f} | "
                f"{n / ours['occluded'] / 1e6:.2f} |")
        agree = []
        for k in others:
            r = res[k]
            line += (f" {n / r['rays'] / 1e6:.2f} | {r['rays'] / ours['rays']:.2f}x |"
                     f" {r['rays'] / ours1['rays']:.2f}x |")
            if k == "embree":
                line += f" {n / r['occluded'] / 1e6:.2f} |"
            agree.append(f"{k} {agreement(ours['prim'], r['prim']) * 100:.2f}%")
        line += " " + ", ".join(agree) + " |"
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
