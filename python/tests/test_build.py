"""hlbvh.build / build_boxes: inputs, options, zero-copy, errors, stats."""

import math

import numpy as np
import pytest

import hlbvh
from conftest import nodes_bytes, random_mesh


@pytest.fixture
def mesh():
    return random_mesh(np.random.default_rng(1), 500)


def test_build_gives_a_valid_tree(mesh):
    v, f = mesh
    bvh = hlbvh.build(v, f)
    assert isinstance(bvh, hlbvh.Bvh)
    bvh.validate()
    assert bvh.is_valid()
    assert bvh.kind == "triangles"
    assert bvh.input_primitives == 500
    assert len(bvh) == len(bvh.nodes) == bvh.stats["nodes"]
    assert sorted(bvh.prim_order.tolist()) == list(range(500))
    assert bvh.sah_cost() > 0


def test_stats_keys(mesh):
    v, f = mesh
    s = hlbvh.build(v, f, threads=1).stats
    for key in ["stages_ms", "build_ms", "triangles", "excluded", "clusters", "morton_collision_rate",
                "peak_bytes", "builder", "backend", "nodes", "leaves", "max_depth", "leaf_size_histogram"]:
        assert key in s, key
    assert s["builder"] == "hlbvh" and s["backend"] == "cpu"
    assert s["triangles"] == 500 and s["excluded"] == 0
    assert s["nodes"] == 2 * s["leaves"] - 1
    assert sum(size * count for size, count in s["leaf_size_histogram"].items()) == 500
    assert list(s["stages_ms"])[0] == "prepare"
    assert math.isclose(sum(s["stages_ms"].values()), s["build_ms"], rel_tol=1e-6, abs_tol=1e-6)


def test_zero_copy_for_fitting_arrays(mesh):
    v, f = mesh
    bvh = hlbvh.build(v, f)
    assert bvh.vertices is v and bvh.faces is f
    assert bvh._mesh_pointers == (v.__array_interface__["data"][0], f.__array_interface__["data"][0])
    fu = f.astype(np.uint32)
    bvh_u = hlbvh.build(v, fu)
    assert bvh_u._mesh_pointers[1] == fu.__array_interface__["data"][0]
    assert nodes_bytes(bvh_u) == nodes_bytes(bvh)


def test_converted_inputs_give_the_same_tree(mesh):
    v, f = mesh
    ref = hlbvh.build(v, f)
    for vv, ff in [(v.astype(np.float64), f.astype(np.int64)), (v, f.astype(np.uint16)),
                   (np.asfortranarray(v), np.asfortranarray(f)), (v.tolist(), f.tolist())]:
        bvh = hlbvh.build(vv, ff)
        assert nodes_bytes(bvh) == nodes_bytes(ref)
        assert bvh.prim_order.tobytes() == ref.prim_order.tobytes()
        # a conversion is a copy, kept by the tree
        assert bvh.faces is not ff
        assert bvh.vertices.dtype == np.float32 and bvh.faces.dtype == np.uint32
        assert (bvh.vertices is vv) == (vv is v)
    # a strided (non-contiguous) view is copied, not misread
    big = np.zeros((len(v), 6), np.float32)
    big[:, ::2] = v
    assert nodes_bytes(hlbvh.build(big[:, ::2], f)) == nodes_bytes(ref)


def test_float64_rounds_to_nearest_float32(mesh):
    v, f = mesh
    v64 = v.astype(np.float64) + 1e-12
    assert nodes_bytes(hlbvh.build(v64, f)) == nodes_bytes(hlbvh.build(v64.astype(np.float32), f))


def test_soup_equals_indexed(mesh):
    v, f = mesh
    soup = v[f].reshape(-1, 3)
    a, b = hlbvh.build(v, f), hlbvh.build(soup)
    assert b.faces is None
    assert nodes_bytes(a) == nodes_bytes(b)
    b.validate()


def test_empty_and_all_excluded():
    empty = hlbvh.build(np.zeros((0, 3), np.float32))
    assert len(empty) == 0 and len(empty.prim_order) == 0 and empty.nodes.dtype == hlbvh.NODE_DTYPE
    empty.validate()
    nan = hlbvh.build(np.full((6, 3), np.nan, np.float32))
    assert len(nan) == 0 and nan.stats["excluded"] == 2


def test_nan_and_inf_triangles_are_excluded(mesh):
    v, f = mesh
    v = v.copy()
    v[f[3, 0]] = np.nan
    v[f[10, 2]] = [np.inf, 0, 0]
    bad = {i for i in range(len(f)) if not np.isfinite(v[f[i]]).all()}
    bvh = hlbvh.build(v, f)
    assert bvh.stats["excluded"] == len(bad) >= 2
    assert set(bvh.prim_order.tolist()) == set(range(len(f))) - bad
    bvh.validate()


def test_options_and_presets(mesh):
    v, f = mesh
    assert hlbvh.preset_options("balanced") == hlbvh.preset_options()
    assert hlbvh.preset_options("quality")["morton_bits"] == 63
    assert hlbvh.preset_options("quality")["bottom_merge_size"] == 32
    assert hlbvh.preset_options("balanced")["bottom_merge_size"] == 0
    assert hlbvh.preset_options("balanced")["size_bits"] == 0
    assert hlbvh.preset_options("balanced")["extra_cluster_bits"] == 2
    assert hlbvh.preset_options("fast")["extra_cluster_bits"] == 0
    assert hlbvh.preset_options("fast")["size_bits"] == 2
    for leaf in [1, 2, 16]:
        bvh = hlbvh.build(v, f, max_leaf_size=leaf)
        assert bvh.max_leaf_size == leaf
        assert max(bvh.stats["leaf_size_histogram"]) <= leaf
        bvh.validate()
    for preset in ["fast", "balanced", "quality"]:
        hlbvh.build(v, f, preset=preset).validate()
    a = hlbvh.build(v, f, preset="quality")
    b = hlbvh.build(v, f, **hlbvh.preset_options("quality"))
    assert nodes_bytes(a) == nodes_bytes(b)
    hlbvh.build(v, f, morton_bits=63, cluster_bits=0, sah_bins=2, traversal_cost=2, intersection_cost=0.5,
                threads=1).validate()
    # Clusters of a few triangles each, so that there are bottom ranges to merge.
    merged = hlbvh.build(v, f, cluster_bits=6, bottom_merge_size=16)
    merged.validate()
    split = hlbvh.build(v, f, cluster_bits=6)
    assert nodes_bytes(merged) != nodes_bytes(split)
    assert merged.sah_cost() < split.sah_cost()
    coarse = hlbvh.build(v, f, cluster_bits=3)  # 500 triangles in 8 cells: clusters far over 24
    assert coarse.stats["cluster_bits"] == 5
    assert hlbvh.build(v, f, cluster_bits=3, extra_cluster_bits=0).stats["cluster_bits"] == 3
    # Size classes split the cells' clusters where the triangles' sizes differ.
    sized = hlbvh.build(v, f, cluster_bits=3, extra_cluster_bits=0, size_bits=2)
    plain = hlbvh.build(v, f, cluster_bits=3, extra_cluster_bits=0)
    sized.validate()
    assert sized.stats["cluster_bits"] == 5
    assert sized.stats["clusters"] > plain.stats["clusters"]
    assert nodes_bytes(sized) != nodes_bytes(plain)
    # Cells stretch along y where triangles are much longer in y (a height field whose noise is
    # many times its spacing); cubic cells otherwise.
    n = 61
    gx, gz = np.meshgrid(np.arange(n, dtype=np.float32), np.arange(n, dtype=np.float32))
    heights = np.random.default_rng(4).uniform(0, 12, (n, n)).astype(np.float32)
    grid_v = np.stack([gx.ravel(), heights.ravel(), gz.ravel()], 1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    grid_f = np.concatenate([np.stack([a, b, c], 1), np.stack([b, d, c], 1)]).astype(np.int32)
    fitted = hlbvh.build(grid_v, grid_f)
    cubic = hlbvh.build(grid_v, grid_f, fit_cells=False)
    fitted.validate()
    assert fitted.stats["cell_stretch"][0] == 0 and fitted.stats["cell_stretch"][2] == 0
    assert fitted.stats["cell_stretch"][1] >= 1
    assert cubic.stats["cell_stretch"] == (0, 0, 0)
    assert fitted.sah_cost() < cubic.sah_cost()
    assert hlbvh.preset_options()["fit_cells"] is True


def test_threads_do_not_change_the_tree(mesh):
    v, f = mesh
    assert nodes_bytes(hlbvh.build(v, f, threads=1)) == nodes_bytes(hlbvh.build(v, f, threads=2))


def test_sweep_builder(mesh):
    v, f = mesh
    sweep = hlbvh.build(v, f, builder="sweep")
    sweep.validate()
    assert sweep.stats["builder"] == "sweep"
    assert sweep.sah_cost() <= hlbvh.build(v, f).sah_cost() * 1.5


def test_build_boxes():
    rng = np.random.default_rng(3)
    lo = rng.random((300, 3)).astype(np.float32)
    hi = lo + rng.random((300, 3)).astype(np.float32) * 0.1
    hi[7] = lo[7] - 1  # inverted: excluded
    bvh = hlbvh.build_boxes(lo, hi)
    assert bvh.kind == "boxes" and bvh.stats["boxes"] == 300 and bvh.stats["excluded"] == 1
    assert 7 not in bvh.prim_order.tolist()
    assert bvh._mesh_pointers == (lo.__array_interface__["data"][0], hi.__array_interface__["data"][0])
    bvh.validate()
    bvh.validate(lo.astype(np.float64), hi)
    with pytest.raises(hlbvh.InvalidInput):
        bvh.ray_cast(np.zeros((1, 3)), np.ones((1, 3)))
    with pytest.raises(ValueError, match="same number of rows"):
        hlbvh.build_boxes(lo, hi[:5])


# ---- errors ---------------------------------------------------------------------------------


def test_unknown_option_is_a_type_error(mesh):
    v, f = mesh
    with pytest.raises(TypeError, match="max_leaf"):
        hlbvh.build(v, f, max_leaf=4)
    with pytest.raises(TypeError, match="'bogus'"):
        hlbvh.build_boxes(v, v, bogus=1)
    with pytest.raises(TypeError, match="max_leaf_size must be an int"):
        hlbvh.build(v, f, max_leaf_size="4")
    with pytest.raises(TypeError, match="max_leaf_size must be an int"):
        hlbvh.build(v, f, max_leaf_size=4.0)
    with pytest.raises(TypeError, match="fit_cells"):
        hlbvh.build(v, f, fit_cells=1)
    with pytest.raises(TypeError, match="max_leaf_size must be an int"):
        hlbvh.build(v, f, max_leaf_size=np.bool_(True))
    # numpy's integers are integers (they have __index__), numpy's floats are not
    assert hlbvh.build(v, f, max_leaf_size=np.int64(4), threads=np.uint8(1)).max_leaf_size == 4
    with pytest.raises(TypeError, match="max_leaf_size must be an int"):
        hlbvh.build(v, f, max_leaf_size=np.float32(4))


def test_bad_option_values(mesh):
    v, f = mesh
    cases = [dict(morton_bits=31), dict(cluster_bits=-1), dict(sah_bins=1), dict(max_leaf_size=0),
             dict(max_leaf_size=2000), dict(traversal_cost=0), dict(intersection_cost=math.nan),
             dict(threads=-1), dict(max_leaf_size=2**40), dict(bottom_merge_size=1), dict(bottom_merge_size=33),
             dict(size_bits=-1), dict(size_bits=4),
             dict(extra_cluster_bits=-1), dict(extra_cluster_bits=5)]
    for kw in cases:
        with pytest.raises(hlbvh.InvalidOption) as e:
            hlbvh.build(v, f, **kw)
        assert isinstance(e.value, ValueError) and isinstance(e.value, hlbvh.Error)
        assert list(kw)[0] in str(e.value)
    with pytest.raises(hlbvh.InvalidOption, match="preset"):
        hlbvh.build(v, f, preset="best")
    with pytest.raises(hlbvh.InvalidOption, match="backend"):
        hlbvh.build(v, f, backend="gpu")
    with pytest.raises(hlbvh.InvalidOption, match="builder"):
        hlbvh.build(v, f, builder="lbvh")


def test_shape_and_dtype_errors_name_the_argument(mesh):
    v, f = mesh
    with pytest.raises(ValueError, match=r"vertices must have shape \(N, 3\).*\(500, 2\)"):
        hlbvh.build(v[:, :2], f)
    with pytest.raises(ValueError, match=r"vertices.*\(1500,\)"):
        hlbvh.build(v.ravel(), f)
    with pytest.raises(ValueError, match=r"faces must have shape.*\(500, 4\)"):
        hlbvh.build(v, np.zeros((500, 4), np.int32))
    with pytest.raises(TypeError, match="vertices must be float32 or float64, got int32"):
        hlbvh.build(v.astype(np.int32), f)
    with pytest.raises(TypeError, match="faces must be an integer array.*float32"):
        hlbvh.build(v, f.astype(np.float32))
    with pytest.raises(TypeError, match="faces must be an integer array.*bool"):
        hlbvh.build(v, f > 3)
    with pytest.raises(TypeError, match="vertices must be"):
        hlbvh.build("not an array", f)
    # arrays that DLPack cannot export are named with their dtype, which is what to change
    with pytest.raises(TypeError, match=r"vertices must be.*dtype >f4"):
        hlbvh.build(v.astype(">f4"), f)
    with pytest.raises(TypeError, match=r"vertices must be.*dtype object"):
        hlbvh.build(v.astype(object), f)
    with pytest.raises(hlbvh.InvalidInput, match="multiple of 3"):
        hlbvh.build(v[:10])


@pytest.mark.parametrize("dtype", [np.int32, np.int64, np.int16])
def test_negative_index_names_the_row(mesh, dtype):
    v, f = mesh
    f = f.astype(dtype)
    f[17, 1] = -4
    with pytest.raises(ValueError, match=r"faces\[17\] = \(\d+, -4, \d+\): negative vertex index") as e:
        hlbvh.build(v, f)
    assert isinstance(e.value, hlbvh.InvalidInput)


def test_index_out_of_range_names_the_triangle(mesh):
    v, f = mesh
    f = f.copy()
    f[42, 2] = len(v)
    with pytest.raises(hlbvh.InvalidInput, match=f"triangle 42: vertex index {len(v)} out of range") as e:
        hlbvh.build(v, f)
    assert isinstance(e.value, ValueError)
    f64 = f.astype(np.int64)
    f64[42, 2] = 2**33
    with pytest.raises(ValueError, match=r"faces\[42\].*32 bits"):
        hlbvh.build(v, f64)


def test_cuda_backend_without_a_device(mesh):
    if hlbvh.cuda_available():
        pytest.skip("a CUDA device is present")
    v, f = mesh
    msg = "without the CUDA backend" if not hlbvh.built_with_cuda else "no usable CUDA device"
    with pytest.raises(hlbvh.InvalidOption, match=msg):
        hlbvh.build(v, f, backend="cuda")
    bvh = hlbvh.build(v, f, backend="auto")  # falls back to the CPU
    assert bvh.stats["backend"] == "cpu"
    with pytest.raises(hlbvh.InvalidOption):
        bvh.ray_cast(np.zeros((1, 3)), np.ones((1, 3)), backend="cuda")
    assert bvh.ray_cast(np.zeros((1, 3)), np.ones((1, 3)), backend="auto").t.shape == (1,)


def test_exception_hierarchy():
    assert issubclass(hlbvh.Error, RuntimeError)
    assert issubclass(hlbvh.InvalidInput, hlbvh.Error) and issubclass(hlbvh.InvalidInput, ValueError)
    assert issubclass(hlbvh.InvalidOption, hlbvh.Error) and issubclass(hlbvh.InvalidOption, ValueError)
    assert issubclass(hlbvh.OutOfMemory, hlbvh.Error) and issubclass(hlbvh.OutOfMemory, MemoryError)
    assert issubclass(hlbvh.ValidationError, hlbvh.Error)


def test_docstrings():
    for obj in [hlbvh.build, hlbvh.build_boxes, hlbvh.load, hlbvh.Bvh, hlbvh.Bvh.ray_cast, hlbvh.Bvh.occluded,
                hlbvh.Bvh.closest_point, hlbvh.Bvh.overlaps, hlbvh.Bvh.refit, hlbvh.Bvh.validate,
                hlbvh.Bvh.save, hlbvh.DeviceBvh, hlbvh.preset_options, hlbvh]:
        assert obj.__doc__ and len(obj.__doc__) > 40, obj
    assert "stats['excluded']" in hlbvh.build.__doc__


def test_huge_pages_can_be_turned_off_and_trees_stay_the_same():
    v, f = random_mesh(np.random.default_rng(11), 60000)
    assert hlbvh.huge_pages_enabled()  # the default
    first = hlbvh.build(v, f)
    hlbvh.set_huge_pages(False)
    try:
        assert not hlbvh.huge_pages_enabled()
        hlbvh.release_cached_memory()  # fresh blocks under the new setting
        second = hlbvh.build(v, f)
    finally:
        hlbvh.set_huge_pages(True)
    assert np.array_equal(first.nodes, second.nodes)
    assert np.array_equal(first.prim_order, second.prim_order)


def test_release_cached_memory_keeps_live_trees():
    # A mesh large enough for blocks the pool caches (1 MiB and more): built, released, rebuilt.
    v, f = random_mesh(np.random.default_rng(7), 60000)
    first = hlbvh.build(v, f)
    before = nodes_bytes(first)
    hlbvh.release_cached_memory()
    first.validate()  # the live tree's arrays were not released
    assert nodes_bytes(first) == before
    again = hlbvh.build(v, f)
    assert nodes_bytes(again) == before
