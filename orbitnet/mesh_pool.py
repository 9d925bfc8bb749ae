"""The meshes one process's renderer holds for training, loaded on first use.

:class:`MeshPool` maps a data set's mesh indices to resident :class:`orbitnet.render.MeshRef`
objects of one :class:`orbitnet.render.Renderer`: a mesh is loaded (from the import cache when
it holds the file) the first time a batch draws it, kept while it is used, and unloaded from the
renderer least recently used first when the pool holds more meshes than ``capacity`` or more
bytes than ``max_bytes``. An evicted mesh is loaded again when a batch draws it; it renders the
same pixels, so a stream does not depend on what was evicted. A mesh that fails to load is
warned about once and left out.

The bytes of a mesh are those it takes in the renderer's GPU-resident cache (on llvmpipe, host
memory): its vertices, indices, material table entries and texture layers, from
:meth:`orbitnet.render.Renderer.stats` (:func:`resident_bytes`).
"""

from __future__ import annotations

import warnings
from collections import OrderedDict
from pathlib import Path

__all__ = ["MeshPool", "skipping_mesh", "resident_bytes", "VERTEX_BYTES", "INDEX_BYTES", "MATERIAL_BYTES"]

#: Bytes of one vertex in the renderer's vertex buffer (``orbit::Vertex``: position, normal, uv,
#: colour, material), of one index, and of one material table entry (two RGBA32F texels).
VERTEX_BYTES, INDEX_BYTES, MATERIAL_BYTES = 40, 4, 32

_MIB = 1024 * 1024


def skipping_mesh(name, error: Exception) -> str:
    """The warning for a mesh left out, naming it once (a load error starts with its path)."""
    return f"skipping mesh {error}" if str(error).startswith(str(name)) else f"skipping mesh {name}: {error}"


def _layer_bytes(texture_size: int) -> int:
    """Bytes of one RGBA8 texture layer with its full mipmap chain."""
    size, total = int(texture_size), 0
    while size > 0:
        total += size * size * 4
        size >>= 1
    return total


def resident_bytes(stats: dict, texture_size: int = 256, capacity: bool = False) -> int:
    """The bytes of a renderer's mesh cache, from :meth:`orbitnet.render.Renderer.stats`.

    Parameters
    ----------
    stats : dict
        ``Renderer.stats()``.
    texture_size : int
        The renderer's ``texture_size`` (256 by default).
    capacity : bool
        False: the bytes the resident meshes use; True: the bytes the cache's buffers and texture
        array hold (they grow by doubling and do not shrink when meshes are unloaded).
    """
    v, i, m, t = (
        ("vertex_capacity", "index_capacity", "material_capacity", "texture_layer_capacity")
        if capacity
        else ("vertices", "indices", "materials", "texture_layers")
    )
    return (
        stats[v] * VERTEX_BYTES
        + stats[i] * INDEX_BYTES
        + stats[m] * MATERIAL_BYTES
        + stats[t] * _layer_bytes(texture_size)
    )


class MeshPool:
    """The meshes of one process's renderer, loaded on first use and evicted least recently used.

    Parameters
    ----------
    renderer : orbitnet.render.Renderer
        The process's renderer; the pool loads into it and unloads from it.
    sources : list
        Mesh files (``Path``) and in-memory meshes (:class:`orbitnet.meshes.Mesh`), by index.
    capacity : int
        Meshes kept resident at most.
    up, forward : str
        Axes of the mesh files (see :meth:`orbitnet.render.Renderer.load`).
    max_triangles : int, optional
        Triangle budget of each mesh file.
    max_bytes : int, optional
        Byte budget of the resident meshes (:func:`resident_bytes`); None: no limit. After every
        load the pool holds at most this many bytes. The meshes of one batch (those drawn since
        :meth:`start_batch`) stay resident until the next batch starts, so the budget must hold
        them together; a mesh larger than the budget, or a batch whose meshes do not fit, raises
        ``ValueError`` naming them.
    texture_size : int
        The renderer's ``texture_size``, to count texture bytes.

    Attributes
    ----------
    loads, evictions : int
        Meshes loaded (first loads and reloads) and unloaded to keep within the limits.
    """

    def __init__(
        self,
        renderer,
        sources: list,
        capacity: int,
        up: str,
        forward: str,
        max_triangles=None,
        max_bytes: int | None = None,
        texture_size: int = 256,
    ):
        if max_bytes is not None and (isinstance(max_bytes, bool) or not isinstance(max_bytes, int) or max_bytes < 1):
            raise ValueError(f"max_bytes must be a positive integer or None, got {max_bytes!r}")
        self.renderer, self.sources, self.capacity = renderer, sources, capacity
        self.up, self.forward, self.max_triangles = up, forward, max_triangles
        self.max_bytes, self.texture_size = max_bytes, int(texture_size)
        self.resident: OrderedDict[int, object] = OrderedDict()
        self.sizes: dict[int, int] = {}  # bytes of every mesh loaded once, resident or not
        self.bytes = 0  # of the resident meshes
        self.pinned: set[int] | None = None  # the meshes of the batch being drawn, once batches start
        self.failed: set[int] = set()
        self.loads = self.evictions = 0

    def start_batch(self) -> None:
        """The previous batch is rendered: its meshes may be evicted from now on, and the meshes
        :meth:`get` returns from now on stay resident until the next call. Without it, every
        mesh but the one just loaded may be evicted."""
        self.pinned = set()

    def _pin(self, i: int) -> None:
        if self.pinned is not None:
            self.pinned.add(i)

    def get(self, i: int):
        """The resident mesh ``i``, loaded if it is not; None when it fails to load (warned)."""
        if i in self.resident:
            self.resident.move_to_end(i)
            self._pin(i)
            return self.resident[i]
        if i in self.sizes:  # a reload: make room first, so the budget holds during the load too
            self._evict(self.sizes[i], i)
        ref = self._load(i)
        if ref is None:
            return None
        self.resident[i] = ref
        self.bytes += self.sizes[i]
        self._pin(i)
        try:
            self._evict(0, i)
        except ValueError:  # the batch does not fit: the pool stays within its budget
            self.renderer.unload(self.resident.pop(i))
            self.bytes -= self.sizes[i]
            raise
        return ref

    def _load(self, i: int):
        from .render import RenderError

        src = self.sources[i]
        before = self._used()
        try:
            if isinstance(src, Path):
                ref = self.renderer.load(src, up=self.up, forward=self.forward, max_triangles=self.max_triangles)
            else:
                ref = self.renderer.add(src)
        except RenderError as e:
            self.failed.add(i)
            warnings.warn(skipping_mesh(src, e), RuntimeWarning, stacklevel=3)
            if len(self.failed) == len(self.sources):
                raise RenderError("every mesh failed to load; see the warnings above") from None
            return None
        self.loads += 1
        size = self.sizes[i] = self._used() - before
        if self.max_bytes is not None and size > self.max_bytes:
            self.renderer.unload(ref)
            raise ValueError(
                f"mesh {self._name(i)} takes {size / _MIB:.1f} MiB in the renderer, more than the mesh "
                f"memory budget of {self.max_bytes / _MIB:.1f} MiB (--mesh-memory): raise the budget or "
                "lower --max-triangles"
            )
        return ref

    def _evict(self, incoming: int, keep: int) -> None:
        """Unload unpinned meshes, least recently used first, until ``incoming`` more bytes and
        one more mesh fit (``keep``, the mesh being loaded, is never unloaded)."""
        pinned = (self.pinned or set()) | {keep}
        count = len(self.resident) + (keep not in self.resident)
        for j in [j for j in self.resident if j not in pinned]:
            over_bytes = self.max_bytes is not None and self.bytes + incoming > self.max_bytes
            if not over_bytes and count <= self.capacity:
                break
            self.renderer.unload(self.resident.pop(j))
            self.bytes -= self.sizes[j]
            self.evictions += 1
            count -= 1
        if self.max_bytes is not None and self.bytes + incoming > self.max_bytes:
            batch = sorted(pinned)
            raise ValueError(
                f"the {len(batch)} meshes one batch draws ({', '.join(self._name(j) for j in batch[:4])}"
                f"{', ...' if len(batch) > 4 else ''}) take {(self.bytes + incoming) / _MIB:.1f} MiB together, "
                f"more than the mesh memory budget of {self.max_bytes / _MIB:.1f} MiB (--mesh-memory): "
                "it must hold the batch's meshes at once; raise it or lower --max-triangles"
            )

    def _used(self) -> int:
        return resident_bytes(self.renderer.stats(), self.texture_size)

    def _name(self, i: int) -> str:
        src = self.sources[i]
        return str(src) if isinstance(src, Path) else getattr(src, "name", f"mesh {i}")

    def stats(self) -> dict:
        """The pool's meshes and bytes: ``meshes``, ``bytes``, ``max_bytes`` (None: no limit),
        ``capacity_bytes`` (the renderer's buffers, :func:`resident_bytes`), ``loads``, ``evictions``."""
        return {
            "meshes": len(self.resident),
            "bytes": self.bytes,
            "max_bytes": self.max_bytes,
            "capacity_bytes": resident_bytes(self.renderer.stats(), self.texture_size, capacity=True),
            "loads": self.loads,
            "evictions": self.evictions,
        }
