"""The meshes one process's renderer holds for training, loaded on first use.

:class:`MeshPool` maps a data set's mesh indices to resident :class:`orbitnet.render.MeshRef`
objects of one :class:`orbitnet.render.Renderer`: a mesh is loaded (or imported from the import
cache) the first time a batch draws it, kept while it is used, and unloaded from the renderer
least recently used first when the pool is full. A mesh that fails to load is warned about once
and left out.
"""

from __future__ import annotations

import warnings
from collections import OrderedDict
from pathlib import Path

__all__ = ["MeshPool", "skipping_mesh"]


def skipping_mesh(name, error: Exception) -> str:
    """The warning for a mesh left out, naming it once (a load error starts with its path)."""
    return f"skipping mesh {error}" if str(error).startswith(str(name)) else f"skipping mesh {name}: {error}"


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
    """

    def __init__(self, renderer, sources: list, capacity: int, up: str, forward: str, max_triangles=None):
        self.renderer, self.sources, self.capacity = renderer, sources, capacity
        self.up, self.forward, self.max_triangles = up, forward, max_triangles
        self.resident: OrderedDict[int, object] = OrderedDict()
        self.failed: set[int] = set()

    def get(self, i: int):
        """The resident mesh ``i``, loaded if it is not; None when it fails to load (warned)."""
        from .render import RenderError

        if i in self.resident:
            self.resident.move_to_end(i)
            return self.resident[i]
        src = self.sources[i]
        try:
            if isinstance(src, Path):
                ref = self.renderer.load(src, up=self.up, forward=self.forward, max_triangles=self.max_triangles)
            else:
                ref = self.renderer.add(src)
        except RenderError as e:
            self.failed.add(i)
            warnings.warn(skipping_mesh(src, e), RuntimeWarning, stacklevel=2)
            if len(self.failed) == len(self.sources):
                raise RenderError("every mesh failed to load; see the warnings above") from None
            return None
        self.resident[i] = ref
        while len(self.resident) > self.capacity:
            _, old = self.resident.popitem(last=False)
            self.renderer.unload(old)
        return ref
