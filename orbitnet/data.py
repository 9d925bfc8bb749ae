"""Training data: pairs of views with their target orbits, rendered on demand or read from disk.

:class:`LiveOrbitData` renders every batch when it is needed (the point of this project): a mesh,
an elevation from the set, two *continuous* start azimuths for the pair, each input's target
orbit views from its own azimuth, lighting and colour jitter, and the **inputs only**
alpha-blended onto random crops of real photographs (paper section 3.4). :class:`StaticOrbitData`
reads the same kind of batches from a ``render_orbits`` folder (the static baseline), and
:class:`RealPairData` reads labelled photographs for stage 2, which feed only the latent
constraints.

Every source is an ``IterableDataset`` of whole :class:`~orbitnet.batch.OrbitBatch` objects
(rendering is batched), used with ``DataLoader(source, batch_size=None, num_workers=W)``.
Batch ``g`` of the stream is drawn from a random generator seeded by ``(seed, rank, g)`` only, so
the stream is reproducible whatever the number of workers, and ``skip_to(g)`` resumes it exactly.
Each DataLoader worker creates its own renderer lazily, after the fork.

The background pool and compositing (:mod:`orbitnet.backgrounds`), :func:`fit_square`
(:mod:`orbitnet.inputs`) and the readers and constants of :mod:`orbitnet.io` and
:mod:`orbitnet.constants` are re-exported here, where they have always been importable.
"""

from __future__ import annotations

import csv
import os
from collections import OrderedDict
from pathlib import Path
from typing import Iterator, Mapping, Sequence

import numpy as np
import torch
from torch.utils.data import IterableDataset, get_worker_info

from .augment import Augment, augmented_batch
from .backgrounds import BackgroundPool, composite_batch
from .batch import OrbitBatch
from .constants import DEFAULT_PROCEDURAL_CARS, IMAGE_SUFFIXES, MESH_SUFFIXES, PAPER_ELEVATIONS, SKIMAGE_PHOTOS
from .geometry_aug import GeometryAug
from .inputs import fit_square
from .io import as_elevations, find_meshes, read_image, read_rgb
from .mesh_pool import MeshPool, skipping_mesh

__all__ = [
    "PAPER_ELEVATIONS",
    "IMAGE_SUFFIXES",
    "MESH_SUFFIXES",
    "SKIMAGE_PHOTOS",
    "read_image",
    "read_rgb",
    "as_elevations",
    "BackgroundPool",
    "find_meshes",
    "LiveOrbitData",
    "StaticOrbitData",
    "RealPairData",
    "composite_batch",
    "fit_square",
    "load_real_image",
    "shuffle_channels",
    "channel_orders",
    "reorder_channels",
    "Augment",
    "skipping_mesh",
]


def _batch_rng(seed: int, rank: int, index: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), int(rank), int(index)])


# -- sources -----------------------------------------------------------------------------------


class _PairStream(IterableDataset):
    """Shared machinery: reproducible batch indices split over ranks and DataLoader workers."""

    def __init__(self, batch_size: int, K: int, steps_per_batch: int | None, seed: int, rank: int, world_size: int):
        for name, v in (("batch_size", batch_size), ("K", K), ("world_size", world_size)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if steps_per_batch is not None and not (1 <= steps_per_batch <= K):
            raise ValueError(f"steps_per_batch must be within [1, K={K}] or None (all views), got {steps_per_batch}")
        if not 0 <= rank < world_size:
            raise ValueError(f"rank must be within [0, world_size={world_size}), got {rank}")
        self.batch_size, self.K, self.steps_per_batch = int(batch_size), int(K), steps_per_batch
        self.seed, self.rank, self.world_size = int(seed), int(rank), int(world_size)
        self.start_batch = 0

    def skip_to(self, batch_index: int) -> None:
        """Make the stream start at batch ``batch_index`` (to resume a run exactly)."""
        if batch_index < 0:
            raise ValueError(f"batch_index must be >= 0, got {batch_index}")
        self.start_batch = int(batch_index)

    def state_dict(self) -> dict:
        return {"seed": self.seed, "rank": self.rank, "start_batch": self.start_batch}

    def load_state_dict(self, state: dict) -> None:
        self.seed = int(state["seed"])
        self.skip_to(int(state["start_batch"]))

    def _steps(self, rng: np.random.Generator) -> np.ndarray:
        if self.steps_per_batch is None or self.steps_per_batch == self.K:
            return np.arange(self.K)
        return np.sort(rng.choice(self.K, size=self.steps_per_batch, replace=False))

    def __iter__(self) -> Iterator[OrbitBatch]:
        info = get_worker_info()
        worker, workers = (0, 1) if info is None else (info.id, info.num_workers)
        g = self.start_batch + worker
        while True:
            yield self.make_batch(g)
            g += workers

    def make_batch(self, index: int) -> OrbitBatch:  # pragma: no cover - abstract
        raise NotImplementedError

    def _background_crops(self, rng: np.random.Generator):
        """Backgrounds of the batch's 2B inputs, each a crop with ``background_prob`` and black
        otherwise: ``(2B, 3, size, size)``; 0.0 (all black) for a stream without photographs."""
        if self.backgrounds is None:
            return 0.0
        B = self.batch_size
        bg = self.backgrounds.crops(2 * B, self.size, rng)
        bg *= (rng.random(2 * B) < self.background_prob)[:, None, None, None]
        return bg


def _rendered_batch(x, targets, steps, theta1, theta2, elevation, pose_diff) -> OrbitBatch:
    """The batch of B rendered pairs: inputs ``x`` and ``targets`` with both sides stacked (first
    sides, then second), the labels as numpy arrays."""
    B = x.shape[0] // 2
    return OrbitBatch(
        x1=x[:B],
        x2=x[B:],
        target1=targets[:B],
        target2=targets[B:],
        steps=torch.from_numpy(steps.astype(np.int64)),
        theta1=torch.from_numpy(theta1.astype(np.float32)),
        theta2=torch.from_numpy(theta2.astype(np.float32)),
        elevation=torch.from_numpy(elevation.astype(np.float32)),
        pose_diff=torch.from_numpy(pose_diff.astype(np.float32)),
        has_target=torch.ones(B, dtype=torch.bool),
    )


def _mesh_sources(meshes) -> list:
    """Mesh files (as paths) and in-memory meshes from a folder, a list of both, or None."""
    if meshes is None:
        return []
    if isinstance(meshes, (str, os.PathLike)):
        meshes = find_meshes(meshes)
    sources = [Path(m) if isinstance(m, (str, os.PathLike)) else m for m in meshes]
    if not sources:
        raise ValueError("meshes: the list is empty")
    for s in sources:
        if isinstance(s, Path) and not s.is_file():
            raise ValueError(f"meshes: {s}: no such file")
    return sources


def _check_fractions(closed: dict, half_open: dict, open_: dict) -> None:
    """LiveOrbitData's options within [0, 1] (``closed``), [0, 1) (``half_open``) and (0, 1)
    (``open_``); ValueError naming one."""
    for name, v in closed.items():
        if not 0.0 <= v <= 1.0:
            raise ValueError(f"{name} must be within [0, 1], got {v}")
    for name, v in half_open.items():
        if not 0.0 <= v < 1.0:
            raise ValueError(f"{name} must be within [0, 1), got {v}")
    for name, v in open_.items():
        if not 0.0 < v < 1.0:
            raise ValueError(f"{name} must be within (0, 1), got {v}")


def _pool_options(cache, mesh_memory, at_once: int) -> tuple[int, int | None]:
    """LiveOrbitData's ``cache`` (at least ``at_once``, the meshes one batch may use) and
    ``mesh_memory`` (MiB or None) as ints; ValueError naming the bad one."""
    if isinstance(cache, bool) or not isinstance(cache, (int, np.integer)) or cache < at_once:
        raise ValueError(f"cache must be an integer >= {at_once} (the meshes one batch may use at once), got {cache!r}")
    if mesh_memory is not None and (
        isinstance(mesh_memory, bool) or not isinstance(mesh_memory, (int, np.integer)) or mesh_memory < 1
    ):
        raise ValueError(f"mesh_memory must be a positive number of MiB or None (no limit), got {mesh_memory!r}")
    return int(cache), None if mesh_memory is None else int(mesh_memory)


class LiveOrbitData(_PairStream):
    """Pairs rendered on demand from meshes (procedural cars by default).

    Parameters
    ----------
    batch_size : int
        Pairs per batch (B).
    K : int
        Orbit length (36: 10-degree steps).
    steps_per_batch : int or None
        Orbit views rendered as targets per batch, a uniform random subset of ``range(K)``
        shared by the batch (None: all K). Render only the views a step decodes.
    size : int
        Image size (64).
    meshes : None, str, PathLike or sequence
        None: ``procedural`` built-in cars. A folder: every mesh under it (:func:`find_meshes`).
        A sequence of paths or :class:`orbitnet.meshes.Mesh` objects.
    procedural : int or None
        Number of distinct built-in procedural cars: by default 256 when ``meshes`` is None and
        none when meshes are given. Meshes and procedural cars together: each pair's object is
        drawn from the meshes with probability ``mesh_share``, else from the procedural cars.
    procedural_version : {1, 2}
        The procedural generator: 1, the boxy saloons of :func:`orbitnet.meshes.procedural_car`
        (default; what every run before version 2 existed used), or 2, the ten body types with
        random lamps and liveries of :func:`orbitnet.meshes.procedural_car_v2`
        (docs/procedural_cars.md).
    mesh_share : float
        See ``procedural``.
    elevations : sequence of float
        The elevation set, degrees (the paper's -10..50 by default); one is drawn per pair.
    continuous : bool
        Draw the pair's start azimuths from [0, 360) (True) or from the K-grid (False, what a
        static dataset can give).
    backgrounds : None, str or PathLike
        Folder of photographs for the inputs (default: scikit-image's); ``background_prob`` is
        the chance an input gets one (else black).
    lighting_jitter, color_jitter : float
        Per-object lighting variation in [0, 1] (see :class:`orbitnet.render.Lighting`), and
        per-object RGB gain spread (gains drawn from 1 +- color_jitter), shared by an input and
        its targets.
    shape_jitter : float
        Shape augmentation in [0, 1): each pair's object is scaled along its own length, width
        and height by independent factors drawn from [1 - shape_jitter, 1], divided by the
        largest of the three (so it keeps its size along one axis and changes its proportions;
        test objects are unscaled). The same for both inputs and their targets, applied before
        the turntable turn, so the azimuths stay exact. Stretches a few real cars into many
        proportions; 0 (default) leaves them as they are and draws nothing from the stream's RNG.
    color_shuffle : float
        Colour augmentation in [0, 1]: the probability that a pair's object has its RGB
        channels put in another order (one of the five others, drawn uniformly), the same for
        both inputs and their targets, so a livery's pattern and shading stay and its colours
        change. 0 (default) draws nothing from the stream's RNG.
    augment : Augment, mapping or None
        Appearance and camera randomisation (:class:`orbitnet.augment.Augment`, or a mapping of
        its options): greyscale, hue, contrast and brightness per pair on inputs and targets
        alike; camera distance and field of view, box jitter, truncation, occluders, blur,
        noise and JPEG on the inputs only. None (default): off, nothing drawn.
    deform, mirror, deform_variants : float, float, int
        Geometric augmentation of the real meshes (``meshes``, not the procedural cars;
        :class:`orbitnet.geometry_aug.GeometryAug`): each has ``deform_variants`` shapes, the
        first as it is and the others with overhangs, wheelbase, roof and taper stretched by up
        to ``deform / 2`` (:class:`orbitnet.render.Deformation`, drawn from ``seed`` and the
        mesh's index), and a pair's car is the mirror image with probability ``mirror``; in the
        canonical frame, so the azimuths stay exact. 0 (default): off, nothing drawn.
    cross_pairs : float
        Probability in [0, 1] that a pair's second input is another car (another mesh of the
        set, drawn as the first is; not in the paper), each input at its own known azimuth with
        its own target orbit, so that the pair loss and the unit swap ask the pose code to mean
        the same for every car. Drawn after everything else; 0 (default): nothing drawn.
    seed, rank, world_size : int
        The stream is a function of these only.
    backend, device, antialias :
        Passed to each process's :class:`orbitnet.render.Renderer`. ``device`` None picks the
        EGL device of ``LOCAL_RANK`` on a multi-GPU run; ``antialias`` None is the renderer's
        default (``"ssaa2"``).
    supersample : int, optional
        The older spelling of ``antialias`` (2 is ``"ssaa2"``); give one or the other.
    max_triangles : int, optional
        Triangle budget of each mesh file (``Renderer.load(max_triangles=...)``): heavier meshes
        are simplified at import. None (default): loaded as they are.
    cache : int
        Meshes kept resident per renderer.
    mesh_memory : int, optional
        Byte budget of the meshes resident per renderer, in MiB (:class:`orbitnet.mesh_pool.MeshPool`):
        beyond it the least recently used meshes are unloaded and loaded again (from the import
        cache) when drawn, with the same pixels. It must hold one batch's meshes at once. None
        (default): no limit but ``cache``.
    up, forward : str
        Axes of the mesh files (see :meth:`orbitnet.render.Renderer.load`).
    """

    def __init__(
        self,
        batch_size: int = 16,
        K: int = 36,
        steps_per_batch: int | None = 8,
        size: int = 64,
        meshes=None,
        procedural: int | None = None,
        procedural_version: int = 1,
        mesh_share: float = 0.5,
        elevations: Sequence[float] = PAPER_ELEVATIONS,
        continuous: bool = True,
        backgrounds: str | os.PathLike | None = None,
        background_prob: float = 1.0,
        lighting_jitter: float = 0.5,
        color_jitter: float = 0.15,
        shape_jitter: float = 0.0,
        color_shuffle: float = 0.0,
        augment: Augment | Mapping[str, float] | None = None,
        deform: float = 0.0,
        mirror: float = 0.0,
        deform_variants: int = 4,
        cross_pairs: float = 0.0,
        seed: int = 0,
        rank: int = 0,
        world_size: int = 1,
        backend: str = "auto",
        device: int | None = None,
        antialias: str | None = None,
        supersample: int | None = None,
        max_triangles: int | None = None,
        cache: int = 512,
        mesh_memory: int | None = None,
        up: str = "auto",
        forward: str = "auto",
    ):
        super().__init__(batch_size, K, steps_per_batch, seed, rank, world_size)
        if not isinstance(size, (int, np.integer)) or size < 8:
            raise ValueError(f"size must be an integer >= 8, got {size!r}")
        self.elevations = np.asarray(as_elevations(elevations), dtype=np.float64)
        _check_fractions(
            dict(
                background_prob=background_prob,
                lighting_jitter=lighting_jitter,
                color_shuffle=color_shuffle,
                cross_pairs=cross_pairs,
            ),
            dict(color_jitter=color_jitter, shape_jitter=shape_jitter),
            dict(mesh_share=mesh_share),
        )
        if procedural is None:
            procedural = DEFAULT_PROCEDURAL_CARS if meshes is None else 0
        if isinstance(procedural, bool) or not isinstance(procedural, (int, np.integer)) or procedural < 0:
            raise ValueError(f"procedural must be a non-negative integer, got {procedural!r}")
        self.sources = _mesh_sources(meshes)
        self.mesh_names = [str(s) if isinstance(s, Path) else getattr(s, "name", "mesh") for s in self.sources]
        self.n_files = len(self.sources)
        self.sources += [("procedural", i) for i in range(int(procedural))]
        if procedural_version not in (1, 2) or isinstance(procedural_version, bool):
            raise ValueError(f"procedural_version must be 1 or 2, got {procedural_version!r}")
        self.procedural_version = int(procedural_version)
        v2 = " v2" if procedural_version == 2 else ""
        self.mesh_names += [f"procedural car{v2} {i}" for i in range(int(procedural))]
        if len(self.sources) < (2 if cross_pairs else 1):
            raise ValueError(
                "cross_pairs needs two meshes or more" if cross_pairs else "no meshes: give meshes or procedural >= 1"
            )
        self.cache_size, self.mesh_memory = _pool_options(
            cache, mesh_memory, min(int(batch_size) * (2 if cross_pairs else 1), len(self.sources))
        )
        self.size, self.continuous, self.mesh_share = int(size), bool(continuous), float(mesh_share)
        self.backgrounds = BackgroundPool(backgrounds) if background_prob > 0 else None
        self.background_prob = float(background_prob)
        self.lighting_jitter, self.color_jitter = float(lighting_jitter), float(color_jitter)
        self.shape_jitter, self.color_shuffle = float(shape_jitter), float(color_shuffle)
        self.augment = Augment.make(augment)
        self.geometry, self.cross_pairs = GeometryAug(deform, mirror, deform_variants), float(cross_pairs)
        self.backend, self.device, self.up, self.forward = backend, device, up, forward
        self.antialias, self.supersample, self.max_triangles = antialias, supersample, max_triangles
        self._renderer = self._pid = None

    def _procedural_seed(self, i: int) -> int:
        return int(np.random.SeedSequence([self.seed, 7919, i]).generate_state(1)[0])

    def _ensure_renderer(self):
        from . import meshes as builtin
        from .render import Renderer

        if self._renderer is None or self._pid != os.getpid():
            device = self.device
            if device is None and self.world_size > 1 and torch.cuda.is_available():
                device = int(os.environ.get("LOCAL_RANK", self.rank))
            self._renderer = Renderer(
                size=self.size,
                backend=self.backend,
                device=device,
                antialias=self.antialias,
                supersample=self.supersample,
            )
            self._pid = os.getpid()
            make = builtin.procedural_car if self.procedural_version == 1 else builtin.procedural_car_v2
            sources = [make(self._procedural_seed(s[1])) if isinstance(s, tuple) else s for s in self.sources]
            max_bytes = None if self.mesh_memory is None else self.mesh_memory * 2**20
            pool_renderer, sources = self.geometry.pool(
                self._renderer, sources, self.n_files, self.seed, self.up, self.forward, self.max_triangles
            )  # with geometric augmentation: the variants of the real meshes
            self._cache = MeshPool(
                pool_renderer, sources, self.cache_size, self.up, self.forward, self.max_triangles, max_bytes
            )
        return self._renderer

    def renderer_info(self) -> dict:
        """The backend and GL strings of this process's renderer."""
        return self._ensure_renderer().info()

    def _draw_object(self, rng: np.random.Generator) -> tuple[int, object]:
        """One mesh of a batch: its index in ``sources`` and its resident ref; meshes that fail to
        load are skipped (warned) and another is drawn."""
        n_files, n_proc = self.n_files, len(self.sources) - self.n_files
        while True:
            if n_files and n_proc:  # both kinds: files with probability mesh_share
                i = (
                    int(rng.integers(n_files))
                    if rng.random() < self.mesh_share
                    else n_files + int(rng.integers(n_proc))
                )
            else:
                i = int(rng.integers(len(self.sources)))
            ref = self._cache.get(self.geometry.pick(i, rng, self.n_files))
            if ref is not None:
                return i, ref

    def _draw_objects(self, rng: np.random.Generator) -> tuple[list, list]:
        """The batch's B meshes: their indices in ``sources`` and their resident refs."""
        self._cache.start_batch()  # the previous batch is rendered: its meshes may be evicted
        drawn = [self._draw_object(rng) for _ in range(self.batch_size)]
        return [i for i, _ in drawn], [ref for _, ref in drawn]

    def _second_objects(self, rng: np.random.Generator, first: list, refs: list) -> list:
        """The meshes of the second inputs: each pair's own, or with probability ``cross_pairs``
        another car (another index of ``sources``; after 64 draws of the same one, that one)."""
        second = list(refs)
        for b in np.nonzero(rng.random(self.batch_size) < self.cross_pairs)[0]:
            for _ in range(64):
                i, ref = self._draw_object(rng)
                if i != first[b]:
                    second[b] = ref
                    break
        return second

    def _render(self, objects, offsets, elevation, theta, seed, scales, camera) -> np.ndarray:
        """``objects`` 0..B-1 are the first inputs, B..2B-1 the second: ``(2B, 1+S, H, W, 4)``, the
        input view first. One call renders everything; with a camera ``(distance, fov)`` for the
        inputs, a second call renders them (same seed and positions: the same lighting)."""
        common = dict(
            elevations=np.concatenate([elevation, elevation])[:, None],
            start_azimuths=np.concatenate([theta[0], theta[1]]),
            lighting={"jitter": self.lighting_jitter},
            seed=seed,
            scales=scales,
        )
        if camera is None:
            return self._renderer.render_orbits(objects, azimuths=offsets, **common)[:, 0]
        inputs = self._renderer.render_orbits(
            objects, azimuths=offsets[:1], distance=camera[0], fov=camera[1], **common
        )[:, 0]
        targets = self._renderer.render_orbits(objects, azimuths=offsets[1:], **common)[:, 0]
        return np.concatenate([inputs, targets], axis=1)

    def make_batch(self, index: int) -> OrbitBatch:
        """Batch ``index`` of the stream (deterministic)."""
        self._ensure_renderer()
        rng = _batch_rng(self.seed, self.rank, index)
        B, K = self.batch_size, self.K
        steps = self._steps(rng)
        first, refs = self._draw_objects(rng)
        elevation = rng.choice(self.elevations, size=B)
        if self.continuous:
            theta = rng.uniform(0.0, 360.0, size=(2, B))
        else:
            theta = rng.integers(K, size=(2, B)) * (360.0 / K)
        offsets = np.concatenate([[0.0], steps * (360.0 / K)])
        scales = None
        if self.shape_jitter > 0:
            scales = 1.0 - self.shape_jitter * rng.random((B, 3))
            scales /= scales.max(axis=1, keepdims=True)
            scales = np.concatenate([scales, scales])  # an object keeps its shape across the pair
        render_seed = int(rng.integers(2**31))
        gains = None
        if self.color_jitter > 0:
            g = rng.uniform(1 - self.color_jitter, 1 + self.color_jitter, size=(B, 3)).astype(np.float32)
            gains = np.concatenate([g, g])  # (2B, 3): an object keeps its colour across the pair
        bg = self._background_crops(rng)
        orders = channel_orders(rng, B, self.color_shuffle) if self.color_shuffle > 0 else None
        aug = self.augment.draw(rng, B, self.size) if self.augment.active else None  # drawn last
        camera = None if aug is None or aug.distance is None else (aug.distance, aug.fov)
        second = self._second_objects(rng, first, refs) if self.cross_pairs > 0 else refs  # drawn after aug
        views = self._render(refs + second, offsets, elevation, theta, render_seed, scales, camera)
        if orders is not None:
            views = reorder_channels(views, orders)
        if aug is None:
            x = composite_batch(views[:, 0], bg, gains)  # (2B, 3, H, W): inputs only on backgrounds
            targets = composite_batch(views[:, 1:], 0.0, None if gains is None else gains[:, None])  # on black
        else:
            x, targets = augmented_batch(views, bg, gains, aug)
        theta1, theta2 = theta[0] % 360.0, theta[1] % 360.0
        return _rendered_batch(x, targets, steps, theta1, theta2, elevation, ((theta2 - theta1) % 360.0) / (360.0 / K))


#: The five channel orders other than RGB, for :func:`shuffle_channels`.
_OTHER_ORDERS = np.array([(0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)])


def shuffle_channels(views: np.ndarray, rng: np.random.Generator, p: float) -> np.ndarray:
    """Colour augmentation of a live batch: RGB channels of some pairs' objects reordered.

    Parameters
    ----------
    views : uint8 (2B, ..., 4)
        Objects ``b`` and ``B + b`` are the two inputs of pair ``b`` (with their targets).
    rng : numpy Generator
        The batch's stream.
    p : float
        Probability that a pair gets one of the five other channel orders.

    Returns
    -------
    uint8, the shape of ``views``; alpha unchanged.
    """
    return reorder_channels(views, channel_orders(rng, views.shape[0] // 2, p))


def channel_orders(rng: np.random.Generator, B: int, p: float) -> np.ndarray:
    """The channel order of each of 2B objects, ``(2B, 3)``: with probability ``p`` a pair gets
    one of the five orders other than RGB (both inputs alike), drawn from ``rng``."""
    order = np.tile(np.arange(3), (B, 1))  # (B, 3)
    picked = rng.random(B) < p
    order[picked] = _OTHER_ORDERS[rng.integers(len(_OTHER_ORDERS), size=int(picked.sum()))]
    return np.concatenate([order, order])  # (2B, 3): both inputs of a pair alike


def reorder_channels(views: np.ndarray, order: np.ndarray) -> np.ndarray:
    """``views`` (uint8 (2B, ..., 4)) with object b's RGB put in ``order[b]``; alpha unchanged."""
    index = order.reshape((order.shape[0],) + (1,) * (views.ndim - 2) + (3,))
    out = views.copy()
    out[..., :3] = np.take_along_axis(views[..., :3], index, axis=-1)
    return out


class StaticOrbitData(_PairStream):
    """Pairs read from a ``render_orbits`` folder: the static baseline of live rendering.

    Azimuths come from the dataset's grid only (K views per orbit); inputs are composited onto
    background crops as in :class:`LiveOrbitData`, targets are the stored views.

    Raises
    ------
    ValueError
        When the folder is not a render_orbits output or its orbits do not have K views.
    """

    def __init__(
        self,
        root: str | os.PathLike,
        batch_size: int = 16,
        K: int = 36,
        steps_per_batch: int | None = 8,
        backgrounds: str | os.PathLike | None = None,
        background_prob: float = 1.0,
        seed: int = 0,
        rank: int = 0,
        world_size: int = 1,
        cache: int = 1024,
    ):
        super().__init__(batch_size, K, steps_per_batch, seed, rank, world_size)
        from .static_data import StaticOrbitIndex

        self.index = StaticOrbitIndex(root)
        if len(self.index.azimuths) != K:
            raise ValueError(
                f"{root}: orbits have {len(self.index.azimuths)} views, the model needs K = {K} "
                f"(render with render_orbits --azimuths {K})"
            )
        self.size = self.index.size
        self.pairs = [(m, e) for m in self.index.meshes for e in self.index.elevations]
        self.backgrounds = BackgroundPool(backgrounds) if background_prob > 0 else None
        self.background_prob = float(background_prob)
        self._orbits: OrderedDict[tuple, np.ndarray] = OrderedDict()
        self._cache = int(cache)

    def _orbit(self, key) -> np.ndarray:
        if key in self._orbits:
            self._orbits.move_to_end(key)
            return self._orbits[key]
        orbit = self.index.load_orbit(*key)
        self._orbits[key] = orbit
        if len(self._orbits) > self._cache:
            self._orbits.popitem(last=False)
        return orbit

    def make_batch(self, index: int) -> OrbitBatch:
        rng = _batch_rng(self.seed, self.rank, index)
        B, K = self.batch_size, self.K
        steps = self._steps(rng)
        keys = [self.pairs[int(i)] for i in rng.integers(len(self.pairs), size=B)]
        k = rng.integers(K, size=(2, B))
        first, second = [], []
        for b, key in enumerate(keys):
            orbit = self._orbit(key)  # (K, H, W, 4)
            first.append(orbit[(k[0, b] + np.concatenate([[0], steps])) % K])
            second.append(orbit[(k[1, b] + np.concatenate([[0], steps])) % K])
        views = np.stack(first + second)  # (2B, 1+S, H, W, 4)
        x = composite_batch(views[:, 0], self._background_crops(rng))
        targets = composite_batch(views[:, 1:], 0.0)
        theta = k * (360.0 / K)
        elevation = np.array([key[1] for key in keys])
        return _rendered_batch(x, targets, steps, theta[0], theta[1], elevation, (k[1] - k[0]) % K)


def load_real_image(path: str | os.PathLike, size: int) -> torch.Tensor:
    """A photograph resized so its longest side is ``size`` and zero-padded square (paper 3.4).

    Returns
    -------
    Tensor, float32, (3, size, size) in [0, 1]
    """
    t = torch.from_numpy(np.ascontiguousarray(read_rgb(path))).permute(2, 0, 1)[None].float() / 255.0
    return fit_square(t, size)[0]


class RealPairData(_PairStream):
    """Labelled photographs for stage 2: pairs of the same object, latent constraints only.

    The folder holds ``labels.csv`` with columns ``image,object,azimuth`` (degrees; optional
    ``elevation``) and the images (crops of one car each, e.g. detection boxes). Pairs are two
    photos of the same object; batches have no targets (``has_target`` False).

    Raises
    ------
    ValueError
        When labels.csv is missing or malformed, or no object has two photos.
    """

    def __init__(
        self,
        root: str | os.PathLike,
        batch_size: int = 16,
        K: int = 36,
        size: int = 64,
        seed: int = 0,
        rank: int = 0,
        world_size: int = 1,
    ):
        super().__init__(batch_size, K, None, seed, rank, world_size)
        self.root, self.size = Path(root), int(size)
        labels = self.root / "labels.csv"
        if not labels.is_file():
            raise ValueError(f"real images: {labels} is missing (columns image,object,azimuth)")
        self.objects: dict[str, list[tuple[Path, float, float]]] = {}
        with labels.open(newline="") as f:
            reader = csv.DictReader(f)
            missing = {"image", "object", "azimuth"} - set(reader.fieldnames or [])
            if missing:
                raise ValueError(f"{labels}: missing columns {sorted(missing)}")
            for line, row in enumerate(reader, start=2):
                try:
                    entry = (self.root / row["image"], float(row["azimuth"]) % 360.0, float(row.get("elevation") or 0))
                except ValueError:
                    raise ValueError(f"{labels}:{line}: bad row {row}") from None
                if not entry[0].is_file():
                    raise ValueError(f"{labels}:{line}: {entry[0]} does not exist")
                self.objects.setdefault(row["object"], []).append(entry)
        self.pairable = sorted(o for o, v in self.objects.items() if len(v) >= 2)
        if not self.pairable:
            raise ValueError(f"{labels}: no object has two photographs to pair")
        self._images: dict[Path, torch.Tensor] = {}

    def _image(self, path: Path) -> torch.Tensor:
        if path not in self._images:
            self._images[path] = load_real_image(path, self.size)
        return self._images[path]

    def make_batch(self, index: int) -> OrbitBatch:
        rng = _batch_rng(self.seed, self.rank, index)
        B, K = self.batch_size, self.K
        x1, x2, t1, t2, el = [], [], [], [], []
        for _ in range(B):
            views = self.objects[self.pairable[int(rng.integers(len(self.pairable)))]]
            i, j = rng.choice(len(views), size=2, replace=False)
            x1.append(self._image(views[i][0]))
            x2.append(self._image(views[j][0]))
            t1.append(views[i][1])
            t2.append(views[j][1])
            el.append(views[i][2])
        t1, t2 = np.array(t1), np.array(t2)
        return OrbitBatch(
            x1=torch.stack(x1),
            x2=torch.stack(x2),
            target1=None,
            target2=None,
            steps=torch.zeros(0, dtype=torch.int64),
            theta1=torch.from_numpy(t1.astype(np.float32)),
            theta2=torch.from_numpy(t2.astype(np.float32)),
            elevation=torch.from_numpy(np.array(el, np.float32)),
            pose_diff=torch.from_numpy((((t2 - t1) % 360.0) / (360.0 / K)).astype(np.float32)),
            has_target=torch.zeros(B, dtype=torch.bool),
        )
