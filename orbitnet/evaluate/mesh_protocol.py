"""The protocol on rendered meshes: turntables of meshes the model has not seen (:func:`evaluate_meshes`)."""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any, Dict, Optional, Sequence

import numpy as np
import torch

from ..backgrounds import BackgroundPool, composite_batch
from ..constants import PAPER_ELEVATIONS
from ..data import skipping_mesh
from ..io import as_elevations, find_meshes, to_uint8
from ..pose import PoseEstimator
from ..splits import DEFAULT_SPLIT
from .orbits import check_estimator, check_pairs, evaluate_orbits, protocol_renderer, reference_orbits
from .provenance import describe_backgrounds, mesh_families
from .reports import MeshEvaluation

__all__ = ["evaluate_meshes", "iter_test_views"]


def _mesh_sources(meshes) -> list:
    if isinstance(meshes, (str, os.PathLike)):
        return list(find_meshes(meshes))
    items = list(meshes)
    if not items:
        raise ValueError("meshes: the list is empty")
    return [Path(m) if isinstance(m, (str, os.PathLike)) else m for m in items]


def iter_test_views(
    renderer,
    sources,
    elevations,
    views: int,
    backgrounds,
    rng: np.random.Generator,
    *,
    continuous: bool = True,
    lighting=None,
    up: str = "auto",
    forward: str = "auto",
):
    """The test views of :func:`evaluate_meshes`, one mesh at a time.

    Yields ``(name, x, offsets)``: ``x`` float (E * V, 3, S, S) in [0, 1], elevation-major, each
    view composited onto its own crop of ``backgrounds`` (or black), and the V azimuths
    ``offsets`` (degrees) shared by the elevations. Meshes that fail to load are skipped with a
    warning. The draws from ``rng`` are the protocol's: azimuths, then crops, mesh by mesh.
    """
    from ..render import RenderError

    elev = np.asarray(elevations, dtype=np.float64)
    E, V, size = elev.size, int(views), renderer.size
    for src in sources:
        name = str(src) if isinstance(src, Path) else getattr(src, "name", "mesh")
        try:
            ref_m = renderer.load(src, up=up, forward=forward) if isinstance(src, Path) else renderer.add(src)
        except RenderError as e:
            warnings.warn(skipping_mesh(name, e), RuntimeWarning, stacklevel=2)
            continue
        if continuous:
            offsets = np.sort(rng.uniform(0.0, 360.0, size=V))
        else:
            offsets = (np.arange(V) * (360.0 / V) + rng.uniform(0.0, 360.0)) % 360.0
        try:
            imgs = renderer.render_orbits([ref_m], azimuths=offsets, elevations=elev, lighting=lighting)[
                0
            ]  # (E, V, H, W, 4)
        finally:
            renderer.unload(ref_m)
        flat = imgs.reshape(E * V, size, size, 4)
        bg = backgrounds.crops(E * V, size, rng) if backgrounds is not None else 0.0
        yield name, composite_batch(flat, bg), offsets


def _orbits_of_views(estimator: PoseEstimator, test_views, elev: np.ndarray, V: int) -> Dict[str, Any]:
    """Orbits and labels of every test view (:func:`iter_test_views`), and the views of one orbit to plot."""
    E = elev.size
    orbits, azimuths, groups, mesh_of, elev_of, names = [], [], [], [], [], []
    plot_views: Dict[str, Any] = {}
    for name, x, offsets in test_views:
        X = estimator.orbits(x)  # (E*V, K, 2)
        m = len(names)
        names.append(name)
        orbits.append(X)
        azimuths.append(np.tile(offsets, E))
        groups.append(m * E + np.repeat(np.arange(E), V))
        mesh_of.append(np.full(E * V, m))
        elev_of.append(np.repeat(elev, V))
        if not plot_views:
            e = int(np.argmin(np.abs(elev - 20.0)))  # a middle elevation shows the car best
            sl = slice(e * V, (e + 1) * V)
            plot_views = {
                "images": to_uint8(x[sl].permute(0, 2, 3, 1)),  # (V, S, S, 3)
                "f_pose": X[sl, 0].numpy(),
                "azimuths": offsets.copy(),
                "mesh": name,
                "elevation": float(elev[e]),
            }
    if not names:
        from ..render import RenderError

        raise RenderError("every mesh failed to load; see the warnings above")
    return {
        "names": names,
        "orbits": torch.cat(orbits),
        "azimuths": np.concatenate(azimuths),
        "groups": np.concatenate(groups),
        "mesh": np.concatenate(mesh_of),
        "elevation": np.concatenate(elev_of),
        "view_reference": np.concatenate([np.repeat(np.arange(E), V) for _ in names]),
        "plot_views": plot_views,
    }


def _check_arguments(estimator: PoseEstimator, elevations, views, pairs: Optional[int]) -> tuple[np.ndarray, int]:
    """:func:`evaluate_meshes`' argument checks, before anything is rendered: the elevations (E,)
    float64 and the views per orbit."""
    check_estimator(estimator)
    if isinstance(views, bool) or not isinstance(views, (int, np.integer)) or views < 2:
        raise ValueError(f"views must be an integer >= 2 (pairs need two views), got {views!r}")
    check_pairs(pairs)
    return np.asarray(as_elevations(elevations), dtype=np.float64), int(views)


def _scored(got: Dict[str, Any], ref_orbits, elev: np.ndarray, reference_azimuth: float, pairs: Optional[int], rng):
    """(reports, relative, absolute) of the test views' orbits (:func:`_orbits_of_views`) gauged against the
    reference's, the per-pair and per-view arrays labelled with their mesh and elevation."""
    result = evaluate_orbits(
        got["orbits"],
        got["azimuths"],
        got["groups"],
        reference_orbits=ref_orbits,
        reference_azimuths=np.full(elev.size, float(reference_azimuth)),
        view_reference=got["view_reference"],
        pairs=pairs,
        rng=rng,
    )
    rel, ab = result["relative"], result["absolute"]
    first = rel["index"][:, 0]
    rel.update(mesh=got["mesh"][first], elevation=got["elevation"][first])
    ab.update(mesh=got["mesh"], elevation=got["elevation"])
    reports = {"relative": rel.pop("reports"), "absolute": ab.pop("reports")}
    return reports, rel, ab


def _mesh_protocol(
    estimator: PoseEstimator,
    renderer,
    got: Dict[str, Any],
    elev: np.ndarray,
    V: int,
    continuous: bool,
    pairs: Optional[int],
    rel,
    ab,
    backgrounds,
    ref_name: str,
    reference_azimuth: float,
    seed: int,
) -> Dict[str, Any]:
    """The ``protocol`` record of :func:`evaluate_meshes` (``got``: :func:`_orbits_of_views`): what was
    measured, and how."""
    info = renderer.info()
    return {
        "meshes": got["names"],
        "elevations": elev.tolist(),
        "views_per_orbit": V,
        "azimuths": "uniform random in [0, 360)" if continuous else "grid k*360/views from a random start",
        "pairs_per_orbit": pairs if pairs is not None else V * (V - 1) // 2,
        "relative_pairs": int(rel["true"].size),
        "absolute_views": int(ab["true"].size),
        "backgrounds": describe_backgrounds(backgrounds),
        "reference": {
            "mesh": ref_name,
            "azimuth": float(reference_azimuth),
            "background": "black",
            "elevation": "that of the view",
        },
        "K": estimator.K,
        "image_size": estimator.image_size,
        "seed": int(seed),
        "sign": "relative = theta_j - theta_i, counter-clockwise seen from above, (-180, 180]",
        "renderer": {k: info.get(k) for k in ("backend", "device", "gl_renderer")},
    }


def evaluate_meshes(
    estimator: PoseEstimator,
    meshes,
    elevations: Sequence[float] = PAPER_ELEVATIONS,
    backgrounds=None,
    renderer=None,
    *,
    views: int = 36,
    continuous: bool = True,
    pairs: Optional[int] = None,
    reference=None,
    reference_azimuth: float = 0.0,
    lighting=None,
    seed: int = 0,
    up: str = "auto",
    forward: str = "auto",
    split=DEFAULT_SPLIT,
) -> MeshEvaluation:
    """Render turntables of unseen meshes and measure absolute and relative pose, with intervals.

    Protocol. For every mesh and elevation, ``views`` views are rendered at azimuths drawn
    uniformly from [0, 360) (``continuous=True``, so that sub-bin precision is measurable) or
    at ``k * 360 / views`` from a random start; each view is composited onto its own random
    crop of a photograph (``backgrounds``) or black, as a test photograph would be.

    * **Relative pose**: every pair ``(i, j)``, ``i < j``, of views of the same mesh at the
      same elevation (at most ``pairs`` per orbit), estimate ``theta_j - theta_i``.
    * **Absolute pose**: each view gauged against a synthetic reference view of known
      azimuth (paper section 3.5): ``reference`` rendered on black at ``reference_azimuth`` and
      the view's elevation; ``theta = reference_azimuth + difference(reference, view)``.
    * **Intervals**: 95% bootstrap over cars (a body family of ``split`` is one car).

    Parameters
    ----------
    estimator : PoseEstimator
    meshes : folder, or sequence of mesh paths / :class:`orbitnet.meshes.Mesh`
        A folder is searched with :func:`orbitnet.io.find_meshes`. Meshes that fail to load
        are skipped with a warning.
    elevations : sequence of float
        Degrees (default: the paper's -10..50, :data:`orbitnet.constants.PAPER_ELEVATIONS`).
    backgrounds, renderer : None, folder, or BackgroundPool; orbitnet.render.Renderer, optional
        ``None``: black; a new renderer of size ``estimator.image_size``.
    views : int
        Views per mesh and elevation (>= 2); ``continuous``: azimuths uniform, or on a grid.
    pairs : int, optional
        Pairs per orbit (default all ``views * (views - 1) / 2``).
    reference, reference_azimuth : Mesh or path, float
        The synthetic reference object (default a procedural car, seed
        :data:`orbitnet.reference.REFERENCE_CAR_SEED`) and its azimuth, degrees.
    lighting : orbitnet.render.Lighting or mapping, optional
        Default: the renderer's fixed light. ``seed``: azimuths, backgrounds, pairs, bootstrap.
    up, forward : str, axes of the mesh files (:meth:`orbitnet.render.Renderer.load`).
    split : split name, path, Split or None
        Body families (:mod:`orbitnet.splits`) that group the meshes into cars, recorded with
        the split of each mesh in ``protocol["split"]``; ``None``: each mesh is a car.

    Returns
    -------
    MeshEvaluation
    """
    elev, V = _check_arguments(estimator, elevations, views, pairs)
    sources = _mesh_sources(meshes)
    renderer = protocol_renderer(renderer, estimator.image_size)
    backgrounds = BackgroundPool(backgrounds) if isinstance(backgrounds, (str, os.PathLike)) else backgrounds
    rng = np.random.default_rng(seed)
    # (E, K, 2): the synthetic reference, one view per elevation, on black
    ref_orbits, ref_name = reference_orbits(
        estimator, renderer, reference, reference_azimuth, elev, up, forward, lighting
    )
    test_views = iter_test_views(
        renderer, sources, elev, V, backgrounds, rng, continuous=continuous, lighting=lighting, up=up, forward=forward
    )
    got = _orbits_of_views(estimator, test_views, elev, V)
    reports, rel, ab = _scored(got, ref_orbits, elev, reference_azimuth, pairs, rng)
    protocol = _mesh_protocol(
        estimator, renderer, got, elev, V, continuous, pairs, rel, ab, backgrounds, ref_name, reference_azimuth, seed
    )
    cars, protocol["split"] = mesh_families(got["names"], split)  # the bootstrap's cars: body families
    result = MeshEvaluation(reports=reports, protocol=protocol, relative=rel, absolute=ab, views=got["plot_views"])
    return result.add_confidence(estimator.calibration).add_intervals(cars, unit=protocol["split"]["unit"], seed=seed)
