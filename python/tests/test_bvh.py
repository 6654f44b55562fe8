"""hlbvh.Bvh: zero-copy views, the format, save / load, the CLI's bytes, validate, refit."""

import gc
import subprocess

import numpy as np
import pytest

import hlbvh
from conftest import BUNNY, CLI, have_cli, nodes_bytes, random_mesh


@pytest.fixture
def mesh():
    return random_mesh(np.random.default_rng(7), 400)


def test_nodes_view_shares_the_trees_memory(mesh):
    v, f = mesh
    bvh = hlbvh.build(v, f)
    a, b = bvh.nodes, bvh.nodes
    assert a.dtype == hlbvh.NODE_DTYPE and a.dtype.itemsize == 32
    # every access views the same memory: no copy
    assert a.__array_interface__["data"][0] == b.__array_interface__["data"][0]
    assert bvh.prim_order.__array_interface__["data"][0] == bvh.prim_order.__array_interface__["data"][0]
    assert bvh.prim_order.dtype == np.uint32
    assert not a.flags.writeable and not bvh.prim_order.flags.writeable
    with pytest.raises(ValueError):
        a["a"][0] = 5


def test_views_keep_the_tree_alive(mesh):
    v, f = mesh
    bvh = hlbvh.build(v, f)
    expect = nodes_bytes(bvh)
    order = bvh.prim_order.copy()
    nodes, prims = bvh.nodes, bvh.prim_order
    del bvh
    gc.collect()
    hlbvh.build(v * 2, f)  # reuse freed memory if it had been freed
    assert nodes.tobytes() == expect
    assert (prims == order).all()


def test_node_encoding_follows_the_format(mesh):
    v, f = mesh
    bvh = hlbvh.build(v, f, max_leaf_size=4)
    n = bvh.nodes
    leaf = (n["b"] & hlbvh.LEAF_FLAG) != 0
    first, count = n["a"][leaf], n["b"][leaf] & 0x7FFFFFFF
    assert (first == np.concatenate(([0], np.cumsum(count)[:-1]))).all()
    assert count.sum() == len(bvh.prim_order) and count.max() <= 4
    inner = np.flatnonzero(~leaf)
    assert (n["a"][inner] == inner + 1).all()
    assert len(n) == 2 * leaf.sum() - 1
    assert (n["lo"] <= n["hi"]).all()
    tris = v[f]
    for k in np.flatnonzero(leaf)[:20]:
        prims = bvh.prim_order[n["a"][k]:n["a"][k] + (n["b"][k] & 0x7FFFFFFF)]
        assert (tris[prims].min(axis=(0, 1)) >= n["lo"][k]).all()
        assert (tris[prims].max(axis=(0, 1)) <= n["hi"][k]).all()


def test_save_load_round_trip_byte_for_byte(mesh, tmp_path):
    v, f = mesh
    bvh = hlbvh.build(v, f)
    p1, p2 = tmp_path / "a.bvh", tmp_path / "b.bvh"
    bvh.save(p1)
    assert p1.stat().st_size == 48 + 32 * len(bvh.nodes) + 4 * len(bvh.prim_order)
    loaded = hlbvh.load(p1)
    assert loaded.kind == "file" and loaded.vertices is None
    assert nodes_bytes(loaded) == nodes_bytes(bvh)
    assert loaded.prim_order.tobytes() == bvh.prim_order.tobytes()
    assert loaded.max_leaf_size == bvh.max_leaf_size and loaded.input_primitives == 400
    loaded.save(str(p2))
    assert p1.read_bytes() == p2.read_bytes()
    # the file layout of docs/FORMAT.md, read with numpy
    raw = p1.read_bytes()
    assert raw[:8] == b"HLBVHBIN"
    assert raw[48:48 + 32 * len(bvh.nodes)] == nodes_bytes(bvh)
    # queries need the mesh then; or attach it while loading
    with pytest.raises(hlbvh.InvalidInput, match="no mesh"):
        loaded.ray_cast(np.zeros((1, 3)), np.ones((1, 3)))
    loaded.validate(v, f)
    attached = hlbvh.load(p1, v, f)
    assert attached.kind == "triangles" and attached.vertices is v
    o, d = np.zeros((8, 3), np.float32) - 0.5, np.ones((8, 3), np.float32)
    assert attached.ray_cast(o, d).t.tobytes() == bvh.ray_cast(o, d).t.tobytes()
    assert loaded.ray_cast(o, d, vertices=v, faces=f).prim.tolist() == bvh.ray_cast(o, d).prim.tolist()


def test_load_rejects_bad_files(mesh, tmp_path):
    v, f = mesh
    bad = tmp_path / "bad.bvh"
    bad.write_bytes(b"not a bvh file at all")
    with pytest.raises(hlbvh.InvalidInput):
        hlbvh.load(bad)
    good = tmp_path / "good.bvh"
    hlbvh.build(v, f).save(good)
    bad.write_bytes(good.read_bytes()[:-4])
    with pytest.raises(hlbvh.InvalidInput):
        hlbvh.load(bad)
    with pytest.raises(hlbvh.Error):
        hlbvh.load(tmp_path / "missing.bvh")
    with pytest.raises(hlbvh.ValidationError):
        hlbvh.load(good, v + 10, f)  # boxes no longer hold the triangles
    with pytest.raises(hlbvh.Error):
        hlbvh.build(v, f).save(tmp_path / "no" / "such" / "dir.bvh")
    # a corrupt tree that the header and sizes cannot tell: its root's right child points back at
    # the root (a ray_cast then looped forever)
    data = bytearray(good.read_bytes())
    data[48 + 28:48 + 32] = (0).to_bytes(4, "little")
    bad.write_bytes(bytes(data))
    with pytest.raises(hlbvh.InvalidInput, match="not a valid BVH"):
        hlbvh.load(bad)
    with pytest.raises(TypeError, match="path must be a str"):
        hlbvh.load(bytes(good))
    with pytest.raises(TypeError, match="faces given without vertices"):
        hlbvh.load(good, None, f)
    # a NUL would end the path where the C library reads it: "good.bvh\0x" loaded good.bvh
    with pytest.raises(ValueError, match="null byte"):
        hlbvh.load(str(good) + "\0x")
    with pytest.raises(ValueError, match="null byte"):
        hlbvh.build(v, f).save(str(tmp_path / "nul.bvh") + "\0x")
    assert not (tmp_path / "nul.bvh").exists()


def test_validate_reports_a_wrong_mesh(mesh):
    v, f = mesh
    bvh = hlbvh.build(v, f)
    bvh.validate()
    moved = v + np.float32(1.0)
    assert not bvh.is_valid(moved, f)
    with pytest.raises(hlbvh.ValidationError) as e:
        bvh.validate(moved)  # faces=None: the tree's own faces
    assert str(e.value)
    assert not bvh.is_valid(v, f[:-1])


def test_refit_follows_moved_vertices(mesh):
    v, f = mesh
    bvh = hlbvh.build(v, f)
    order = bvh.prim_order.copy()
    moved = v * np.float32(2.0) + np.float32(0.25)
    assert bvh.refit(moved) is bvh
    assert bvh.vertices is moved and bvh.faces is f
    bvh.validate()
    bvh.validate(moved, f)
    assert (bvh.prim_order == order).all()
    assert not bvh.is_valid(v, f)
    # the queries now use the moved mesh
    o, d = np.full((4, 3), -1, np.float32), np.ones((4, 3), np.float32)
    fresh = hlbvh.build(moved, f)
    assert np.array_equal(bvh.ray_cast(o, d).t, fresh.ray_cast(o, d).t)
    with pytest.raises(hlbvh.InvalidInput, match="triangles"):
        bvh.refit(moved[:30], f[:10])
    with pytest.raises(TypeError):
        bvh.refit(None)


def test_refit_boxes():
    rng = np.random.default_rng(5)
    lo = rng.random((100, 3)).astype(np.float32)
    hi = lo + 0.05
    bvh = hlbvh.build_boxes(lo, hi)
    bvh.refit(lo + 3, hi + 3)
    bvh.validate()
    assert not bvh.is_valid(lo, hi)


def test_same_bytes_as_the_cli(bunny, tmp_path):
    if not have_cli():
        pytest.skip(f"{CLI} not built (scripts/build.sh builds it)")
    v, f = bunny
    out = tmp_path / "cli.bvh"
    subprocess.run([str(CLI), "build", str(BUNNY), "--out", str(out)], check=True, capture_output=True)
    bvh = hlbvh.build(v, f)
    ours = tmp_path / "py.bvh"
    bvh.save(ours)
    assert ours.read_bytes() == out.read_bytes()
    r = subprocess.run([str(CLI), "validate", str(ours), str(BUNNY)], capture_output=True, text=True)
    assert r.returncode == 0 and "valid" in r.stdout


def test_bunny(bunny, tmp_path):
    v, f = bunny
    bvh = hlbvh.build(v, f)
    bvh.validate()
    assert bvh.stats["triangles"] == len(f) == 69666
    assert bvh.stats["excluded"] == 0
    bvh.save(tmp_path / "b.bvh")
    assert nodes_bytes(hlbvh.load(tmp_path / "b.bvh", v, f)) == nodes_bytes(bvh)
