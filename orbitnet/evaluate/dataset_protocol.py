"""The protocol on photographs with known azimuths (EPFL Multi-View Car, PASCAL3D+): :func:`evaluate_dataset`."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from ..constants import PAPER_ELEVATIONS
from ..datasets import average_viewpoint_precision, load_crops
from ..io import to_uint8
from ..pose import PoseEstimator
from .orbits import check_estimator, check_pairs, evaluate_orbits, protocol_renderer, reference_orbits
from .reports import MeshEvaluation

__all__ = ["evaluate_dataset", "read_detections", "HEADLINE_LABELS"]

#: Labels of the headline figures in ``protocol["headline"]``, by key: absolute pose first (the
#: paper's headline on EPFL is absolute acc-36 against the synthetic reference).
HEADLINE_LABELS = {
    "absolute/accuracy_36": "absolute acc-36 (against the synthetic reference; the paper's headline)",
    "relative/accuracy_36": "relative acc-36 (pairs of frames within a sequence)",
    "absolute/accuracy_24": "acc-24 (ground-truth boxes)",
    "detections/avp_24": "AVP-24 (detections file)",
}


def read_detections(path) -> List[Tuple[str, Tuple[float, float, float, float], float]]:
    """A detections file: one CSV line ``image_id,x1,y1,x2,y2,score`` per detection (docs/datasets.md).

    Boxes are in PASCAL's pixels, 1-based and inclusive (as the annotations and the R-CNN boxes of
    Render for CNN); they are returned 0-based, ``x2``/``y2`` exclusive. Blank lines and lines
    starting with ``#`` are skipped, and so is a first line ``image_id,...`` (a header).

    Raises
    ------
    ValueError
        A missing file or a malformed line (named with its number).
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"detections file {path} does not exist")
    out = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        toks = [t.strip() for t in line.split(",")]
        if not line.strip() or line.lstrip().startswith("#") or (n == 1 and toks[0] == "image_id"):
            continue
        try:
            if len(toks) != 6:
                raise ValueError
            x1, y1, x2, y2, score = (float(t) for t in toks[1:])
        except ValueError:
            raise ValueError(f"{path}:{n}: expected 'image_id,x1,y1,x2,y2,score', got {line.strip()!r}") from None
        if not (x2 >= x1 and y2 >= y1) or not np.isfinite([x1, y1, x2, y2, score]).all():
            raise ValueError(f"{path}:{n}: the box must have x2 >= x1 and y2 >= y1, got {line.strip()!r}")
        out.append((toks[0], (x1 - 1.0, y1 - 1.0, x2, y2), score))
    return out


def _detections_avp(estimator, dataset, detections, ref_orbits, ref_index: int, crop: bool) -> Dict[str, Any]:
    """AVP-24 of the model's absolute azimuths on the crops of the given detections against the data set's
    objects (:func:`average_viewpoint_precision`); the detections' boxes crop the image of their record."""
    from types import SimpleNamespace

    dets = read_detections(detections) if isinstance(detections, (str, Path)) else list(detections)
    if not dets:
        raise ValueError(f"no detections in {detections}")
    image_dir = getattr(dataset, "image_dir", None)
    if image_dir is None:
        raise ValueError(f"{type(dataset).__name__}: detections need a data set with images by record (PASCAL3D+)")
    by_record = {s.record: s.path for s in dataset.samples}
    crops = [SimpleNamespace(path=by_record.get(d[0], Path(image_dir) / f"{d[0]}.jpg"), box=d[1]) for d in dets]
    X = estimator.orbits(load_crops(crops, estimator.image_size, crop))  # (D, K, 2)
    est = evaluate_orbits(X, np.zeros(len(dets)), None, reference_orbits=ref_orbits[ref_index])["absolute"]["fourier"]
    gt = [(s.record, s.box, s.azimuth, bool(getattr(s, "difficult", False))) for s in dataset.samples]
    r = average_viewpoint_precision([(d[0], d[1], d[2], a) for d, a in zip(dets, est)], gt, bins=24)
    return {
        "file": str(detections) if isinstance(detections, (str, Path)) else "given",
        "detections": len(dets),
        "iou": 0.5,
        "ap": r["ap"],
        "avp_24": r["avp"],
        "viewpoint_accuracy_24": r["viewpoint_accuracy"],
        "label": HEADLINE_LABELS["detections/avp_24"],
    }


def _headline(reports: Dict[str, Any], det: Optional[Dict[str, Any]], groups) -> List[Dict[str, Any]]:
    """The headline figures, labelled, absolute pose first: EPFL's absolute and relative acc-36,
    PASCAL3D+'s acc-24 with ground-truth boxes and, with detections, AVP-24 (Fourier estimates)."""
    keys = ["absolute/accuracy_36", "relative/accuracy_36"] if groups is not None else ["absolute/accuracy_24"]
    out = []
    for key in keys:
        task, metric = key.split("/")
        if task in reports:
            out.append({"key": key, "label": HEADLINE_LABELS[key], "value": reports[task]["fourier"][metric]})
    if det is not None:
        out.append({"key": "detections/avp_24", "label": det["label"], "value": det["avp_24"]})
    return out


def _sample_elevations(dataset, samples: list, reference_elevation: float):
    """Which samples have a known elevation (N,) bool, and the elevation of each (N,) float64, degrees:
    its own, or ``reference_elevation`` where it has none (EPFL)."""
    known = np.array([getattr(s, "elevation", None) is not None for s in samples])
    elev = np.array(
        [
            float(getattr(s, "elevation", None) or 0.0) if k else float(reference_elevation)
            for s, k in zip(samples, known)
        ]
    )
    bad = np.flatnonzero(~np.isfinite(elev) | (np.abs(elev) > 90))
    if bad.size:
        raise ValueError(
            f"{type(dataset).__name__}: sample {int(bad[0])} "
            f"({getattr(samples[bad[0]], 'path', '?')}) has elevation {elev[bad[0]]}, "
            "not within [-90, 90] degrees"
        )
    return known, elev


def _group_names(dataset, groups, n: int):
    """Index of each sample's group (N,) int, and the groups' names (EPFL sequences, or the data set)."""
    if groups is None:
        return np.zeros(n, np.int64), [type(dataset).__name__]
    g = np.asarray(groups)
    names_of = list(dict.fromkeys(g.tolist()))
    group_index = np.array([names_of.index(v) for v in g.tolist()])
    return group_index, [f"sequence {v}" for v in names_of]


def _check_arguments(estimator: PoseEstimator, dataset, pairs: Optional[int], reference_elevation: float) -> list:
    """:func:`evaluate_dataset`'s argument checks, before anything is rendered; the data set's samples."""
    check_estimator(estimator)
    check_pairs(pairs)
    if not -90.0 <= float(reference_elevation) <= 90.0:
        raise ValueError(f"reference_elevation must be within [-90, 90] degrees, got {reference_elevation}")
    samples = list(getattr(dataset, "samples", []))
    if not samples:
        raise ValueError(f"{type(dataset).__name__}: no samples to evaluate")
    return samples


def _against_references(
    X,
    az: np.ndarray,
    groups,
    elev: np.ndarray,
    ref_orbits,
    ref_elev: np.ndarray,
    reference_azimuth: float,
    pairs: Optional[int],
    seed: int,
) -> Dict[str, Any]:
    """:func:`evaluate_orbits` of the samples' orbits ``X``, each gauged against the reference rendered at
    the elevation nearest its own (``ref_elev``)."""
    view_ref = np.abs(elev[:, None] - ref_elev[None]).argmin(1)
    return evaluate_orbits(
        X,
        az,
        groups,
        reference_orbits=ref_orbits,
        reference_azimuths=np.full(ref_elev.size, float(reference_azimuth)),
        view_reference=view_ref,
        pairs=pairs,
        rng=np.random.default_rng(seed),
    )


def _split_reports(result: Dict[str, Any], group_index: np.ndarray, elev: np.ndarray):
    """(reports, relative, absolute) of :func:`evaluate_orbits`' ``result``: the reports taken out of the
    per-pair and per-view arrays, which gain each sample's group (``mesh``) and, absolute, ``elevation``."""
    rel, ab = result.get("relative", {}), result["absolute"]
    reports = {}
    if rel:
        reports["relative"] = rel.pop("reports")
        rel.update(mesh=group_index[rel["index"][:, 0]])
    reports["absolute"] = ab.pop("reports")
    ab.update(mesh=group_index, elevation=elev)
    return reports, rel, ab


def _first_group_views(x, X, az: np.ndarray, elev: np.ndarray, group_index: np.ndarray, names: list) -> Dict[str, Any]:
    """The ``views`` of :func:`evaluate_dataset`: up to 36 images of the first group, for the orbit plot."""
    first = np.flatnonzero(group_index == 0)[:36]
    return {
        "images": to_uint8(x[first].permute(0, 2, 3, 1)),  # (<= 36, S, S, 3)
        "f_pose": X[first, 0].numpy(),
        "azimuths": az[first],
        "mesh": names[0],
        "elevation": float(elev[first[0]]),
    }


def _dataset_protocol(
    estimator: PoseEstimator,
    renderer,
    dataset,
    names,
    n: int,
    rel,
    pairs: Optional[int],
    crop: bool,
    ref_name: str,
    reference_azimuth: float,
    reference_elevation: float,
    ref_elev: np.ndarray,
    known: np.ndarray,
    seed: int,
) -> Dict[str, Any]:
    """The ``protocol`` record of :func:`evaluate_dataset`: what was measured, and how."""
    info = renderer.info()
    return {
        "dataset": type(dataset).__name__,
        "root": str(getattr(dataset, "root", "")),
        "labels": getattr(dataset, "labels", "annotations"),  # EPFL: from capture "times" or "frames"
        "meshes": names,
        "images": int(n),
        "relative_pairs": int(rel["true"].size) if rel else 0,
        "absolute_views": int(n),
        "pairs_per_group": pairs,
        "crop": bool(crop),
        "reference": {
            "mesh": ref_name,
            "azimuth": float(reference_azimuth),
            "background": "black",
            "elevation": ("nearest of " + ", ".join(f"{e:g}" for e in ref_elev) + " to the sample's")
            if known.any()
            else float(reference_elevation),
        },
        "K": estimator.K,
        "image_size": estimator.image_size,
        "seed": int(seed),
        "sign": "relative = theta_j - theta_i, counter-clockwise seen from above, (-180, 180]",
        "renderer": {k: info.get(k) for k in ("backend", "device", "gl_renderer")},
    }


def evaluate_dataset(
    estimator: PoseEstimator,
    dataset,
    renderer=None,
    *,
    reference=None,
    reference_azimuth: float = 0.0,
    reference_elevation: float = 10.0,
    pairs: Optional[int] = None,
    seed: int = 0,
    crop: bool = True,
    up: str = "auto",
    forward: str = "auto",
    detections=None,
) -> MeshEvaluation:
    """The paper's protocol on a photograph data set with known azimuths.

    Absolute pose of every image gauged against a synthetic reference view of known azimuth
    (paper section 3.5: on EPFL its acc-36 is the paper's headline; on PASCAL3D+ the
    ``accuracy_24`` of the absolute reports is acc-24 with ground-truth boxes), relative pose over
    pairs of frames of the same group (an EPFL sequence), and AVP-24 from detections.

    Parameters
    ----------
    estimator : PoseEstimator
    dataset : :class:`orbitnet.datasets.EPFLCars`, :class:`orbitnet.datasets.Pascal3DCars` or alike
        Anything with ``samples``, ``azimuths`` (N,) and ``load(size, crop)``; ``groups`` (N,)
        enables relative pose; samples with an ``elevation`` pick the reference rendered at the
        nearest of the paper's elevations (-10..50), the others use ``reference_elevation``.
    renderer : orbitnet.render.Renderer, optional
        Renders the reference (default: a new one of the model's size).
    reference, reference_azimuth : Mesh or path, float
        The synthetic reference object (default: the procedural reference car) and its azimuth.
    reference_elevation : float
        Elevation of the reference for samples of unknown elevation (EPFL), degrees.
    pairs, seed : int, optional
        At most this many pairs per group, drawn at random with ``seed`` (default all).
    crop : bool
        Crop each image to its box (when the data set has one) before resizing.
    detections : path or sequence of (image id, box (x0, y0, x1, y1) 0-based, score), optional
        PASCAL3D+: detections (:func:`read_detections`) whose crops the model gauges against the
        reference at ``reference_elevation``, for AVP-24 (``protocol["detections"]``).

    Returns
    -------
    MeshEvaluation
        ``protocol["meshes"]`` names the groups (EPFL sequences) or is a single entry; per-sample
        arrays carry ``mesh`` (the group's index) and, for absolute pose, ``elevation``.
        ``protocol["headline"]`` lists the headline figures with their labels
        (:data:`HEADLINE_LABELS`), absolute pose first; ``protocol["split"]`` the data set's split.
    """
    samples = _check_arguments(estimator, dataset, pairs, reference_elevation)
    size = estimator.image_size
    renderer = protocol_renderer(renderer, size)
    az = np.asarray(dataset.azimuths, np.float64)
    groups = getattr(dataset, "groups", None)
    known, elev = _sample_elevations(dataset, samples, reference_elevation)
    ref_elev = np.array(sorted(set(PAPER_ELEVATIONS) | {float(reference_elevation)}))
    ref_orbits, ref_name = reference_orbits(estimator, renderer, reference, reference_azimuth, ref_elev, up, forward)
    x = dataset.load(size, crop)  # (N, 3, S, S)
    X = estimator.orbits(x)  # (N, K, 2)
    result = _against_references(X, az, groups, elev, ref_orbits, ref_elev, reference_azimuth, pairs, seed)
    group_index, names = _group_names(dataset, groups, az.size)
    reports, rel, ab = _split_reports(result, group_index, elev)
    views = _first_group_views(x, X, az, elev, group_index, names)
    ref_index = int(np.flatnonzero(ref_elev == float(reference_elevation))[0])
    det = None if detections is None else _detections_avp(estimator, dataset, detections, ref_orbits, ref_index, crop)
    extra = dict(split=getattr(dataset, "split", None), headline=_headline(reports, det, groups))
    args = (names, az.size, rel, pairs, crop, ref_name, reference_azimuth, reference_elevation, ref_elev, known, seed)
    protocol = _dataset_protocol(estimator, renderer, dataset, *args)
    protocol.update(extra, **({} if det is None else {"detections": det}))
    result = MeshEvaluation(reports=reports, protocol=protocol, relative=rel, absolute=ab, views=views)
    return result.add_confidence(estimator.calibration)
