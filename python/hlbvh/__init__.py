"""hlbvh: a fast BVH builder (HLBVH with work queues) over triangles and boxes, with queries.

    import numpy as np
    import hlbvh

    bvh = hlbvh.build(vertices, faces)           # (N, 3) float, (M, 3) int; numpy or torch
    hits = bvh.ray_cast(origins, dirs)           # RayHits(t, prim, u, v); miss: t=inf, prim=-1
    bvh.nodes, bvh.prim_order, bvh.stats         # zero-copy views of the tree, build statistics
    bvh.save("mesh.bvh"); hlbvh.load("mesh.bvh", vertices, faces)

Functions: build, build_boxes, load, preset_options, cuda_available, release_cached_memory,
set_huge_pages, huge_pages_enabled.
Classes: Bvh (host tree with ray_cast, occluded, closest_point, overlaps, refit, validate,
is_valid, sah_cost, save), DeviceBvh (tree in CUDA memory, from CUDA arrays; download()).
Exceptions: Error (RuntimeError) and its subclasses InvalidInput and InvalidOption (also
ValueError), OutOfMemory (also MemoryError), ValidationError.

Input arrays are used without a copy when they already fit (float32 vertices, int32 / uint32
faces, C-contiguous); other dtypes are converted once. Triangles with a NaN or infinite vertex
are excluded from the tree (counted in bvh.stats['excluded']), not reported as errors.
The node layout and file format are those of docs/FORMAT.md in the repository.
"""

import numpy as _np

from ._hlbvh import (
    Bvh,
    ClosestPoints,
    DeviceBvh,
    Error,
    InvalidInput,
    InvalidOption,
    OutOfMemory,
    Overlaps,
    RayHits,
    ValidationError,
    build,
    build_boxes,
    built_with_cuda,
    cuda_available,
    load,
    preset_options,
    release_cached_memory,
    set_huge_pages,
    huge_pages_enabled,
)

__version__ = "0.1.0"

#: numpy dtype of one 32-byte node (docs/FORMAT.md): the dtype of Bvh.nodes.
NODE_DTYPE = _np.dtype({"names": ["lo", "hi", "a", "b"],
                        "formats": [("<f4", (3,)), ("<f4", (3,)), "<u4", "<u4"],
                        "offsets": [0, 12, 24, 28], "itemsize": 32})

#: The top bit of a node's `b` field: set for a leaf.
LEAF_FLAG = 0x80000000

__all__ = [
    "Bvh", "DeviceBvh", "RayHits", "ClosestPoints", "Overlaps",
    "Error", "InvalidInput", "InvalidOption", "OutOfMemory", "ValidationError",
    "build", "build_boxes", "load", "preset_options", "cuda_available", "built_with_cuda",
    "release_cached_memory", "set_huge_pages", "huge_pages_enabled",
    "NODE_DTYPE", "LEAF_FLAG", "__version__",
]
