"""torch tensors in and out: CPU tensors without a copy, CUDA tensors on the GPU (skipped without one)."""

import numpy as np
import pytest

import hlbvh
from conftest import nodes_bytes, random_mesh

torch = pytest.importorskip("torch")


@pytest.fixture
def mesh():
    return random_mesh(np.random.default_rng(4), 300)


def test_cpu_tensors_are_used_in_place(mesh):
    v, f = mesh
    tv, tf = torch.from_numpy(v.copy()), torch.from_numpy(f.copy())
    bvh = hlbvh.build(tv, tf)
    assert bvh.vertices is tv and bvh.faces is tf
    assert bvh._mesh_pointers == (tv.data_ptr(), tf.data_ptr())
    assert nodes_bytes(bvh) == nodes_bytes(hlbvh.build(v, f))
    bvh.validate()


def test_cpu_tensors_of_other_dtypes_are_converted(mesh):
    v, f = mesh
    ref = nodes_bytes(hlbvh.build(v, f))
    for tv, tf in [(torch.from_numpy(v).double(), torch.from_numpy(f).long()),
                   (torch.from_numpy(np.asfortranarray(v)), torch.from_numpy(f).to(torch.int16)),
                   (torch.from_numpy(v).requires_grad_(True), torch.from_numpy(f))]:
        bvh = hlbvh.build(tv, tf)
        assert nodes_bytes(bvh) == ref
        assert bvh.faces is tf or bvh.faces.dtype == np.uint32


def test_negative_index_in_a_tensor(mesh):
    v, f = mesh
    tf = torch.from_numpy(f.astype(np.int64))
    tf[9, 0] = -1
    with pytest.raises(ValueError, match=r"faces\[9\]"):
        hlbvh.build(torch.from_numpy(v), tf)


def test_queries_take_tensors(mesh):
    v, f = mesh
    bvh = hlbvh.build(torch.from_numpy(v), torch.from_numpy(f))
    o = torch.full((16, 3), -1.0)
    d = torch.ones((16, 3))
    a = bvh.ray_cast(o, d)
    b = hlbvh.build(v, f).ray_cast(o.numpy(), d.numpy())
    assert np.array_equal(a.t, b.t) and np.array_equal(a.prim, b.prim)
    moved = torch.from_numpy(v) + 1
    bvh.refit(moved)
    bvh.validate()
    assert bvh.vertices is moved


cuda = pytest.mark.skipif(not (torch.cuda.is_available() and hlbvh.built_with_cuda and hlbvh.cuda_available()),
                          reason="needs a CUDA device and hlbvh built with HLBVH_PIP_CUDA=1")


@cuda
def test_cuda_tensors_build_on_the_gpu(mesh):
    v, f = mesh
    tv, tf = torch.from_numpy(v).cuda(), torch.from_numpy(f).cuda()
    dbvh = hlbvh.build(tv, tf)
    assert isinstance(dbvh, hlbvh.DeviceBvh)
    assert dbvh._mesh_pointers == (tv.data_ptr(), tf.data_ptr())  # no copy
    assert dbvh.stats["backend"] == "cuda"
    nodes = dbvh.nodes
    assert isinstance(nodes, torch.Tensor) and nodes.is_cuda and tuple(nodes.shape) == (len(dbvh), 8)
    host = dbvh.download()
    ref = hlbvh.build(v, f, backend="cpu")
    assert nodes_bytes(host) == nodes_bytes(ref)
    assert host.prim_order.tobytes() == ref.prim_order.tobytes()
    assert nodes.cpu().numpy().tobytes() == nodes_bytes(ref)
    assert dbvh.prim_order.cpu().numpy().tobytes() == ref.prim_order.tobytes()
    host.validate()
    o, d = np.full((8, 3), -1, np.float32), np.ones((8, 3), np.float32)
    assert np.array_equal(host.ray_cast(o, d).t, ref.ray_cast(o, d).t)


@cuda
def test_cuda_tensors_of_other_dtypes(mesh):
    v, f = mesh
    dbvh = hlbvh.build(torch.from_numpy(v).double().cuda(), torch.from_numpy(f).long().cuda())
    assert nodes_bytes(dbvh.download()) == nodes_bytes(hlbvh.build(v, f, backend="cpu"))
    with pytest.raises(ValueError, match="backend='cpu'"):
        hlbvh.build(torch.from_numpy(v).cuda(), backend="cpu")
    with pytest.raises(ValueError, match="same memory"):
        hlbvh.build(torch.from_numpy(v).cuda(), torch.from_numpy(f))


@cuda
def test_host_arrays_on_the_cuda_backend(mesh):
    v, f = mesh
    bvh = hlbvh.build(v, f, backend="cuda")
    assert bvh.stats["backend"] == "cuda"
    assert nodes_bytes(bvh) == nodes_bytes(hlbvh.build(v, f, backend="cpu"))
