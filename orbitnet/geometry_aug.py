"""Geometric augmentation of the real cars of live training data: deformed and mirrored variants.

A few real car bodies are stretched into many with :class:`orbitnet.render.Deformation`, which
changes a body's proportions (front and rear overhang, wheelbase, roof height, taper) or swaps
its left and right in the canonical frame, before the turntable turn: the azimuth labels of a
pair stay exact. :class:`GeometryAug` says how (``deform`` strength, ``mirror`` probability,
``variants`` shapes per car); :class:`orbitnet.data.LiveOrbitData` uses it in two places:

* :meth:`GeometryAug.pool` gives the process's :class:`orbitnet.mesh_pool.MeshPool` its sources:
  every variant of every real mesh (files and in-memory meshes given as ``meshes``; the
  procedural cars are left as they are), then the procedural cars, and the renderer as the pool
  sees it (:class:`VariantRenderer`, which uploads a variant with its deformation). Variant 0 of
  a mesh is the mesh as it is; variant ``j >= 1`` has its five stretches drawn uniformly from
  ``[-deform / 2, deform / 2]`` by a generator seeded with the run's seed, the mesh's index and
  ``j`` only, so every process, rank and session makes the same shapes.
* :meth:`GeometryAug.pick` turns a pair's drawn mesh into its pool index, drawing the variant
  and the mirror from the batch's generator, only what is on: with both off nothing is drawn and
  the indices are the meshes', so the stream is byte-identical to a stream without this module.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["GeometryAug", "MeshVariant", "VariantRenderer", "STRETCHES"]

#: The stretches of :class:`orbitnet.render.Deformation` that ``deform`` draws, in its order.
STRETCHES = ("front_overhang", "rear_overhang", "wheelbase", "roof", "taper")

#: The largest stretch a deformation takes (the renderer's contract); ``deform = 1`` reaches it.
MAX_STRETCH = 0.5


@dataclass(frozen=True)
class MeshVariant:
    """A real mesh (a ``Path`` or an :class:`orbitnet.meshes.Mesh`) with its deformation."""

    source: object
    deformation: object  # orbitnet.render.Deformation
    name: str

    def __str__(self) -> str:
        return self.name


class VariantRenderer:
    """A :class:`orbitnet.render.Renderer` as a mesh pool sees it: ``add`` of a
    :class:`MeshVariant` loads or adds its source with its deformation; everything else is the
    renderer's."""

    def __init__(self, renderer, up: str, forward: str, max_triangles=None):
        self.renderer, self.up, self.forward, self.max_triangles = renderer, up, forward, max_triangles

    def add(self, mesh, **kwargs):
        if not isinstance(mesh, MeshVariant):
            return self.renderer.add(mesh, **kwargs)
        if isinstance(mesh.source, Path):
            return self.renderer.load(
                mesh.source,
                up=self.up,
                forward=self.forward,
                max_triangles=self.max_triangles,
                deform=mesh.deformation,
            )
        return self.renderer.add(mesh.source, deform=mesh.deformation)

    def __getattr__(self, name: str):
        return getattr(self.renderer, name)


def _fraction(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number within [0, 1], got {value!r:.80}")
    if not 0.0 <= value <= 1.0:  # NaN too
        raise ValueError(f"{name} must be within [0, 1], got {value!r}")
    return float(value)


@dataclass(frozen=True)
class GeometryAug:
    """How the real cars of a live stream are deformed and mirrored.

    Parameters
    ----------
    deform : float
        Strength in [0, 1]: each variant's five stretches (:data:`STRETCHES`) are drawn from
        ``[-deform / 2, deform / 2]``; 0 (default): no deformed variants.
    mirror : float
        Probability in [0, 1] that a pair's real car is its mirror image (left and right
        swapped); 0 (default): never.
    variants : int
        Shapes per real car when ``deform > 0``, at least 2: variant 0 is the car as it is, the
        others deformed. A pair draws one uniformly. Each is a mesh of its own in the renderer
        (``variants`` times the memory, twice that with ``mirror``).

    Raises
    ------
    ValueError
        Naming the parameter and its range.
    """

    deform: float = 0.0
    mirror: float = 0.0
    variants: int = 4

    def __post_init__(self) -> None:
        object.__setattr__(self, "deform", _fraction("deform", self.deform))
        object.__setattr__(self, "mirror", _fraction("mirror", self.mirror))
        v = self.variants
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"deform_variants must be a positive integer, got {v!r:.80}")
        if self.deform > 0 and v < 2:
            raise ValueError(
                f"deform_variants must be at least 2 with deform > 0 (variant 0 is the car as it is), got {v}"
            )
        object.__setattr__(self, "variants", int(v))

    @property
    def active(self) -> bool:
        """Whether any real car changes (and the stream draws anything)."""
        return self.deform > 0 or self.mirror > 0

    @property
    def _shapes(self) -> int:
        return self.variants if self.deform > 0 else 1

    @property
    def _mirrors(self) -> tuple:
        """The mirror flags a pair can draw: only those with a positive probability."""
        return {0.0: (False,), 1.0: (True,)}.get(self.mirror, (False, True))

    def deformation(self, seed: int, mesh: int, variant: int, mirrored: bool):
        """The :class:`orbitnet.render.Deformation` of variant ``variant`` of real mesh ``mesh``
        in a run seeded ``seed``."""
        from .render import Deformation  # the compiled renderer, once a stream renders

        stretch = np.zeros(len(STRETCHES))
        if variant > 0:
            rng = np.random.default_rng([int(seed), 104729, int(mesh), int(variant)])
            stretch = self.deform * MAX_STRETCH * rng.uniform(-1.0, 1.0, size=len(STRETCHES))
        return Deformation(**dict(zip(STRETCHES, (float(s) for s in stretch))), mirror=bool(mirrored))

    def pool(self, renderer, sources: list, n_real: int, seed: int, up: str, forward: str, max_triangles=None):
        """The renderer and the sources of the process's mesh pool.

        Parameters
        ----------
        renderer : orbitnet.render.Renderer
        sources : list
            The stream's meshes: ``n_real`` real meshes first, then the procedural cars.
        n_real : int
            Real meshes at the front of ``sources``.
        seed : int
            The run's seed.
        up, forward, max_triangles :
            How the mesh files are loaded.

        Returns
        -------
        (renderer, list)
            ``renderer`` and ``sources`` themselves when nothing is on; else a
            :class:`VariantRenderer` and the variants of each real mesh (``variants`` shapes,
            each with the mirror flags that can be drawn) followed by the procedural cars.
        """
        if not self.active:
            return renderer, sources
        pooled = []
        for i, src in enumerate(sources[:n_real]):
            for j in range(self._shapes):
                for m in self._mirrors:
                    if j == 0 and not m:
                        pooled.append(src)
                        continue
                    what = ", ".join(([f"variant {j}"] if j else []) + (["mirrored"] if m else []))
                    name = f"{src if isinstance(src, Path) else getattr(src, 'name', f'mesh {i}')} ({what})"
                    pooled.append(MeshVariant(src, self.deformation(seed, i, j, m), name))
        return VariantRenderer(renderer, up, forward, max_triangles), pooled + list(sources[n_real:])

    def pick(self, i: int, rng: np.random.Generator, n_real: int) -> int:
        """The pool index of a pair's mesh ``i`` (an index into the stream's sources): for a real
        mesh, a variant and a mirror flag drawn from ``rng`` (only those that are on)."""
        if not self.active:
            return i
        per_mesh = self._shapes * len(self._mirrors)
        if i >= n_real:
            return n_real * per_mesh + (i - n_real)
        j = int(rng.integers(self._shapes)) if self._shapes > 1 else 0
        m = int(rng.random() < self.mirror) if len(self._mirrors) > 1 else 0
        return i * per_mesh + j * len(self._mirrors) + m
