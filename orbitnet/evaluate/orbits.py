"""Evaluation of orbits with known azimuths, whatever their source (rendered meshes, EPFL, PASCAL3D+),
and the pieces both protocols share: argument checks, the renderer and the synthetic reference."""

from __future__ import annotations

from typing import Any, Dict, Optional

import numpy as np
import torch

from ..confidence import confidence_score
from ..metric import METHODS, OrbitComparison, as_angles, compare_orbits, wrap_azimuth, wrap_degrees
from ..pose import PoseEstimator
from ..reference import render_reference
from .reports import pose_report

__all__ = ["evaluate_orbits", "pair_indices", "reference_orbits", "check_estimator", "check_pairs", "protocol_renderer"]


def _estimates(c: OrbitComparison) -> Dict[str, np.ndarray]:
    return {m: c.estimate(m).double().numpy() for m in METHODS}


def pair_indices(groups, pairs: Optional[int], rng: np.random.Generator):
    """The pairs of views ``(i, j)``, ``i < j``, within each group, in order of the groups' appearance.

    Parameters
    ----------
    groups : array (V,)
        Group id of each view.
    pairs : int, optional
        At most this many pairs per group, drawn from ``rng`` without replacement (default: all).
    rng : numpy Generator

    Returns
    -------
    first, second : ndarray, int64, (P,) each
        View indices of each pair.
    """
    g = np.asarray(groups).reshape(-1)
    first, second = [], []
    for gid in dict.fromkeys(g.tolist()):  # groups in order of appearance
        idx = np.flatnonzero(g == gid)
        i, j = np.triu_indices(idx.size, k=1)
        if pairs is not None and i.size > pairs:
            keep = np.sort(rng.choice(i.size, size=pairs, replace=False))
            i, j = i[keep], j[keep]
        first.append(idx[i])
        second.append(idx[j])
    return np.concatenate(first), np.concatenate(second)


def _relative(X: torch.Tensor, az: np.ndarray, groups, pairs: Optional[int], rng) -> Dict[str, Any]:
    g = np.asarray(groups).reshape(-1)
    if g.size != az.size:
        raise ValueError(f"groups must have one entry per view ({az.size}), got {g.size}")
    first_i, second_i = pair_indices(g, pairs, rng)
    if first_i.size == 0:
        raise ValueError("no pairs to evaluate: every group holds a single view")
    c = compare_orbits(X[first_i], X[second_i])
    true = wrap_degrees(az[second_i] - az[first_i])
    est = _estimates(c)
    return {
        "reports": {m: pose_report(est[m], true) for m in METHODS},
        "true": true,
        **est,
        "index": np.stack([first_i, second_i], 1),
        "undirected": c.undirected_degrees.double().numpy(),
        "score": confidence_score(c.amplitude, c.K),
    }


def _absolute(X: torch.Tensor, az: np.ndarray, reference_orbits, reference_azimuths, view_reference) -> Dict[str, Any]:
    R = torch.as_tensor(reference_orbits)
    if R.dim() == 2:
        R = R.unsqueeze(0)
    ref_az = as_angles(
        reference_azimuths if reference_azimuths is not None else np.zeros(R.shape[0]), "reference_azimuths"
    )
    vr = np.zeros(az.size, np.int64) if view_reference is None else np.asarray(view_reference, np.int64)
    if (
        R.dim() != 3
        or ref_az.size != R.shape[0]
        or vr.shape != (az.size,)
        or (vr.size and (vr.min() < 0 or vr.max() >= R.shape[0]))
    ):
        raise ValueError(
            "reference_orbits (R, K, 2), reference_azimuths (R,) and view_reference "
            "(V,) with indices in [0, R) do not fit together"
        )
    c = compare_orbits(R[vr], X)
    est = {m: wrap_azimuth(ref_az[vr] + d) for m, d in _estimates(c).items()}
    true = np.mod(az, 360.0)
    return {
        "reports": {m: pose_report(est[m], true) for m in METHODS},
        "true": true,
        **est,
        "index": np.arange(az.size),
        "score": confidence_score(c.amplitude, c.K),
    }


def evaluate_orbits(
    orbits,
    azimuths,
    groups=None,
    *,
    reference_orbits=None,
    reference_azimuths=None,
    view_reference=None,
    pairs: Optional[int] = None,
    rng: Optional[np.random.Generator] = None,
) -> Dict[str, Any]:
    """Relative and absolute pose estimates and reports from orbits of views with known azimuths.

    Parameters
    ----------
    orbits : Tensor (V, K, 2)
        Generated orbits of V views (:meth:`PoseEstimator.orbits`).
    azimuths : array (V,)
        True azimuth of each view, degrees (the renderer's convention).
    groups : array (V,), optional
        Views with equal group ids show the same object under the same elevation; relative pose
        is measured over pairs ``(i, j)``, ``i < j``, within a group (``theta_j - theta_i``).
        ``None``: no relative evaluation.
    reference_orbits : Tensor (R, K, 2), optional
        Orbits of synthetic reference views; with ``reference_azimuths`` (R,) and
        ``view_reference`` (V,) (which reference gauges each view; default 0), the absolute
        azimuth of each view is ``reference_azimuth + difference(reference, view)``.
    pairs : int, optional
        At most this many pairs per group, drawn at random without replacement (default: all).
    rng : numpy Generator, optional
        For the pair draws.

    Returns
    -------
    dict
        ``"relative"`` and/or ``"absolute"``, each a dict with ``"reports"`` (estimator ->
        :func:`pose_report`) and the per-sample arrays: ``true``, ``bin``, ``fourier``,
        ``parabolic``, ``index`` (views of each pair, or the view) and ``score``, the
        confidence score of each estimate (:func:`orbitnet.confidence.confidence_score`).
    """
    X = torch.as_tensor(orbits)
    az = as_angles(azimuths, "azimuths")
    if X.dim() != 3 or X.shape[0] != az.size:
        raise ValueError(f"orbits must be (V, K, 2) with V = len(azimuths) = {az.size}, got {tuple(X.shape)}")
    rng = rng if rng is not None else np.random.default_rng(0)
    out: Dict[str, Any] = {}
    if groups is not None:
        out["relative"] = _relative(X, az, groups, pairs, rng)
    if reference_orbits is not None:
        out["absolute"] = _absolute(X, az, reference_orbits, reference_azimuths, view_reference)
    if not out:
        raise ValueError("nothing to evaluate: give groups (relative pose) and/or reference_orbits (absolute pose)")
    return out


# --------------------------------------------------------------------------------------------
# Shared by the protocols on meshes and on photographs
# --------------------------------------------------------------------------------------------


def check_estimator(estimator) -> None:
    """Raise ``ValueError`` unless ``estimator`` is a :class:`orbitnet.pose.PoseEstimator`."""
    if not isinstance(estimator, PoseEstimator):
        raise ValueError(f"estimator must be a PoseEstimator, got {type(estimator).__name__}")


def check_pairs(pairs) -> None:
    """Raise ``ValueError`` unless ``pairs`` (pairs per orbit or group) is a positive integer or None."""
    if pairs is not None and (isinstance(pairs, bool) or not isinstance(pairs, (int, np.integer)) or pairs < 1):
        raise ValueError(f"pairs must be a positive integer or None, got {pairs!r}")


def protocol_renderer(renderer, size: int):
    """``renderer``, or a new :class:`orbitnet.render.Renderer` of ``size`` when it is None.

    Raises
    ------
    ValueError
        When the renderer given draws views of another size than the model's ``size``.
    """
    if renderer is None:
        from ..render import Renderer  # the compiled renderer only when a protocol runs

        return Renderer(size=size)
    if renderer.size != size:
        raise ValueError(f"the renderer draws {renderer.size}x{renderer.size} views, the model needs {size}x{size}")
    return renderer


def reference_orbits(
    estimator: PoseEstimator,
    renderer,
    reference,
    reference_azimuth: float,
    elevations: np.ndarray,
    up: str,
    forward: str,
    lighting=None,
):
    """Orbits of the synthetic reference rendered on black at each elevation.

    Returns
    -------
    orbits : Tensor, float32, (E, K, 2)
    name : str
        The reference's name (:func:`orbitnet.reference.render_reference`).
    """
    views, name = render_reference(renderer, reference, reference_azimuth, elevations, up, forward, lighting)
    return estimator.orbits(views), name
