"""The protocol on the user's own photographs: a folder of labelled crops (:func:`evaluate_photos`)."""

from __future__ import annotations

import os
from typing import Optional

import numpy as np
import torch

from ..data import RealPairData, load_real_image
from ..io import to_uint8
from .orbits import check_estimator, check_pairs, evaluate_orbits, protocol_renderer, reference_orbits
from .reports import MeshEvaluation

__all__ = ["evaluate_photos"]


def _photo_protocol(estimator, root, names, n: int, rel, pairs, ref_name: str, reference_azimuth: float, seed: int):
    """The ``protocol`` record of :func:`evaluate_photos`: what was measured, and how."""
    return {
        "photos": os.fspath(root),
        "labels": "labels.csv (image,object,azimuth[,elevation])",
        "meshes": names,
        "images": int(n),
        "relative_pairs": int(rel["true"].size),
        "absolute_views": int(n),
        "pairs_per_object": pairs,
        "backgrounds": "the photographs' own",
        "reference": {
            "mesh": ref_name,
            "azimuth": float(reference_azimuth),
            "background": "black",
            "elevation": "that of the photo (labels.csv; 0 when absent)",
        },
        "K": estimator.K,
        "image_size": estimator.image_size,
        "seed": int(seed),
        "sign": "relative = theta_j - theta_i, counter-clockwise seen from above, (-180, 180]",
    }


def _first_object_views(estimator, x: torch.Tensor, obj: np.ndarray, az: np.ndarray, elev: np.ndarray, names):
    """The ``views`` of :func:`evaluate_photos`: up to 36 photos of the first object, for the orbit plot."""
    first = np.flatnonzero(obj == 0)[:36]
    return {
        "images": to_uint8(x[first].permute(0, 2, 3, 1)),  # (<= 36, S, S, 3)
        "f_pose": estimator.orbits(x[first])[:, 0].numpy(),
        "azimuths": az[first],
        "mesh": names[0],
        "elevation": float(elev[first[0]]),
    }


def evaluate_photos(
    estimator,
    root: str | os.PathLike,
    renderer=None,
    *,
    pairs: Optional[int] = None,
    reference=None,
    reference_azimuth: float = 0.0,
    lighting=None,
    seed: int = 0,
    up: str = "auto",
    forward: str = "auto",
) -> MeshEvaluation:
    """Absolute and relative pose on a folder of labelled photographs, with intervals over objects.

    The folder is the one ``orbitnet train --real`` reads (:class:`orbitnet.data.RealPairData`):
    ``labels.csv`` with columns ``image,object,azimuth`` (degrees; optional ``elevation``, 0 when
    absent) and the crops, one car each.

    * **Absolute pose**: each photo gauged against the synthetic reference rendered on black at
      ``reference_azimuth`` and the photo's elevation.
    * **Relative pose**: every pair of photos of the same object (at most ``pairs`` per object).
    * **Intervals**: 95% bootstrap over objects (:meth:`MeshEvaluation.add_intervals`).

    Parameters
    ----------
    estimator : PoseEstimator
    root : folder holding ``labels.csv``
    renderer : orbitnet.render.Renderer, optional
        For the reference; default a new one of the model's size.
    pairs, reference, reference_azimuth, lighting, seed, up, forward
        As in :func:`orbitnet.evaluate.evaluate_meshes`.

    Returns
    -------
    MeshEvaluation
        ``protocol["meshes"]`` are the objects; per-sample arrays carry ``mesh`` (the object's
        index) and ``elevation``.

    Raises
    ------
    ValueError
        When ``labels.csv`` is missing or malformed, or no object has two photos.
    """
    check_estimator(estimator)
    check_pairs(pairs)
    data = RealPairData(root, size=estimator.image_size)  # the reader of `orbitnet train --real`
    names = sorted(data.objects)
    rows = [(m, *entry) for m, name in enumerate(names) for entry in data.objects[name]]  # (object, path, az, el)
    obj = np.array([r[0] for r in rows], np.int64)
    az = np.array([r[2] for r in rows], np.float64)
    elev = np.array([r[3] for r in rows], np.float64)
    x = torch.stack([load_real_image(r[1], estimator.image_size) for r in rows])  # (N, 3, S, S)
    levels, view_ref = np.unique(elev, return_inverse=True)
    renderer = protocol_renderer(renderer, estimator.image_size)
    ref_orbits, ref_name = reference_orbits(
        estimator, renderer, reference, reference_azimuth, levels, up, forward, lighting
    )  # (U, K, 2): one reference view per distinct elevation
    result = evaluate_orbits(
        estimator.orbits(x),
        az,
        obj,
        reference_orbits=ref_orbits,
        reference_azimuths=np.full(levels.size, float(reference_azimuth)),
        view_reference=view_ref.reshape(-1),
        pairs=pairs,
        rng=np.random.default_rng(seed),
    )
    rel, ab = result["relative"], result["absolute"]
    reports = {"absolute": ab.pop("reports"), "relative": rel.pop("reports")}
    rel.update(mesh=obj[rel["index"][:, 0]], elevation=elev[rel["index"][:, 0]])
    ab.update(mesh=obj, elevation=elev)
    protocol = _photo_protocol(estimator, root, names, obj.size, rel, pairs, ref_name, reference_azimuth, seed)
    views = _first_object_views(estimator, x, obj, az, elev, names)
    res = MeshEvaluation(reports=reports, protocol=protocol, relative=rel, absolute=ab, views=views)
    res.add_confidence(estimator.calibration)
    return res.add_intervals(names, unit="objects", seed=seed)
