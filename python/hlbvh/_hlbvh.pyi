"""Type stubs of hlbvh._hlbvh, the native part of the hlbvh package (nanobind).

The full documentation of every function is in its docstring (help(hlbvh.build), ...)."""

import os
from typing import Any, NamedTuple

import numpy
import numpy.typing

#: Anything array-like: numpy arrays, torch tensors (CPU, or CUDA for build / build_boxes),
#: objects with DLPack or the buffer protocol, nested lists.
ArrayLike = numpy.typing.ArrayLike | Any

built_with_cuda: bool

class Error(RuntimeError):
    """Base of every error raised by the hlbvh library."""

class InvalidInput(Error, ValueError):
    """The input cannot be built or queried as given (index out of range, wrong sizes, bad file)."""

class InvalidOption(Error, ValueError):
    """An option value that cannot be honoured, or the CUDA backend where it is not available."""

class OutOfMemory(Error, MemoryError):
    """A memory allocation of the build failed."""

class ValidationError(Error):
    """Bvh.validate() found a violation of the output contract."""

class RayHits(NamedTuple):
    """Closest hits: t (float32, inf: miss), prim (int64, -1: miss), u, v (float32)."""

    t: numpy.ndarray
    prim: numpy.ndarray
    u: numpy.ndarray
    v: numpy.ndarray

class ClosestPoints(NamedTuple):
    """Closest points: distance, prim (-1 beyond max_dist), point (N, 3), u, v."""

    distance: numpy.ndarray
    prim: numpy.ndarray
    point: numpy.ndarray
    u: numpy.ndarray
    v: numpy.ndarray

class Overlaps(NamedTuple):
    """CSR overlaps: query box q overlaps prims[offsets[q]:offsets[q+1]]."""

    offsets: numpy.ndarray
    prims: numpy.ndarray

class Bvh:
    """A bounding volume hierarchy in host memory (docs/FORMAT.md), with the arrays it was built from."""

    @property
    def nodes(self) -> numpy.ndarray:
        """Read-only structured view (no copy): [('lo','<f4',3), ('hi','<f4',3), ('a','<u4'), ('b','<u4')]."""
    @property
    def prim_order(self) -> numpy.ndarray:
        """Read-only uint32 view (no copy): the input primitive of each leaf slot."""
    @property
    def stats(self) -> dict[str, Any]:
        """Build statistics and tree shape (a new dict on every access)."""
    @property
    def max_leaf_size(self) -> int: ...
    @property
    def input_primitives(self) -> int: ...
    @property
    def kind(self) -> str:
        """'triangles', 'boxes' or 'file'."""
    @property
    def vertices(self) -> Any | None: ...
    @property
    def faces(self) -> Any | None: ...
    @property
    def boxes(self) -> tuple[Any, Any] | None: ...
    @property
    def _mesh_pointers(self) -> tuple[int, int]: ...
    def __len__(self) -> int: ...
    def sah_cost(self) -> float: ...
    def validate(self, vertices: ArrayLike | None = None, faces: ArrayLike | None = None) -> None: ...
    def is_valid(self, vertices: ArrayLike | None = None, faces: ArrayLike | None = None) -> bool: ...
    def save(self, path: str | os.PathLike[str]) -> None: ...
    def refit(self, vertices: ArrayLike, faces: ArrayLike | None = None) -> Bvh: ...
    def ray_cast(
        self,
        origins: ArrayLike,
        dirs: ArrayLike,
        t_min: float | ArrayLike = 0.0,
        t_max: float | ArrayLike = ...,
        vertices: ArrayLike | None = None,
        faces: ArrayLike | None = None,
        *,
        backend: str = "cpu",
        threads: int = 0,
    ) -> RayHits: ...
    def occluded(
        self,
        origins: ArrayLike,
        dirs: ArrayLike,
        t_min: float | ArrayLike = 0.0,
        t_max: float | ArrayLike = ...,
        vertices: ArrayLike | None = None,
        faces: ArrayLike | None = None,
        *,
        backend: str = "cpu",
        threads: int = 0,
    ) -> numpy.ndarray: ...
    def closest_point(
        self,
        points: ArrayLike,
        max_dist: float = ...,
        vertices: ArrayLike | None = None,
        faces: ArrayLike | None = None,
        *,
        backend: str = "cpu",
        threads: int = 0,
    ) -> ClosestPoints: ...
    def overlaps(
        self,
        box_lo: ArrayLike,
        box_hi: ArrayLike,
        vertices: ArrayLike | None = None,
        faces: ArrayLike | None = None,
        *,
        threads: int = 0,
    ) -> Overlaps: ...

class DeviceBvh:
    """A tree in CUDA memory, from hlbvh.build() over CUDA arrays."""

    @property
    def nodes(self) -> Any:
        """(K, 8) uint32 device array (a torch CUDA tensor when torch is installed)."""
    @property
    def prim_order(self) -> Any:
        """(P,) uint32 device array."""
    @property
    def stats(self) -> dict[str, Any]: ...
    @property
    def device(self) -> int: ...
    @property
    def max_leaf_size(self) -> int: ...
    @property
    def input_primitives(self) -> int: ...
    @property
    def kind(self) -> str: ...
    @property
    def vertices(self) -> Any | None: ...
    @property
    def faces(self) -> Any | None: ...
    @property
    def _mesh_pointers(self) -> tuple[int, int]: ...
    def __len__(self) -> int: ...
    def download(self) -> Bvh: ...

def build(
    vertices: ArrayLike,
    faces: ArrayLike | None = None,
    *,
    backend: str = "auto",
    preset: str = "balanced",
    builder: str = "hlbvh",
    morton_bits: int = ...,
    cluster_bits: int = ...,
    extra_cluster_bits: int = ...,
    size_bits: int = ...,
    fit_cells: bool = ...,
    sah_bins: int = ...,
    bottom_merge_size: int = ...,
    max_leaf_size: int = ...,
    traversal_cost: float = ...,
    intersection_cost: float = ...,
    threads: int = ...,
) -> Bvh | DeviceBvh: ...
def build_boxes(
    lo: ArrayLike,
    hi: ArrayLike,
    *,
    backend: str = "auto",
    preset: str = "balanced",
    builder: str = "hlbvh",
    morton_bits: int = ...,
    cluster_bits: int = ...,
    extra_cluster_bits: int = ...,
    size_bits: int = ...,
    fit_cells: bool = ...,
    sah_bins: int = ...,
    bottom_merge_size: int = ...,
    max_leaf_size: int = ...,
    traversal_cost: float = ...,
    intersection_cost: float = ...,
    threads: int = ...,
) -> Bvh | DeviceBvh: ...
def load(path: str | os.PathLike[str], vertices: ArrayLike | None = None, faces: ArrayLike | None = None) -> Bvh: ...
def preset_options(preset: str = "balanced") -> dict[str, int | float]: ...
def cuda_available() -> bool: ...
def release_cached_memory() -> None: ...
def set_huge_pages(enabled: bool) -> None: ...
def huge_pages_enabled() -> bool: ...
