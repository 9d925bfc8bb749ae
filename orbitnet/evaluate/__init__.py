"""Evaluation of pose estimates: error metrics, reports, and the rendered-mesh protocol.

Metrics (all from the circular absolute error ``err = |wrap(pred - true)|`` in ``[0, 180]``)
-----------------------------------------------------------------------------------------
``accuracy_36``
    The fraction with ``bin36(pred) == bin36(true)``: 36 bins of 10 degrees **centred** on
    0, 10, ..., 350 (bin 0 is [-5, 5)), the binning of the PASCAL3D+ toolkit's
    ``find_interval`` used for AVP, and the paper's accuracy-36 on EPFL. For a bin estimate
    (a multiple of 10 degrees) it is the fraction whose true angle lies within +-5 degrees of it.
``within_5``
    The fraction with ``err <= 5``: what "the bin is correct" means for a *relative* pose,
    where there is no fixed grid for the truth; it equals ``accuracy_36`` for bin estimates of
    true angles away from bin edges, and is the fairer measure of sub-bin estimates.
``accuracy_24``
    24 bins of 15 degrees centred on 0, 15, ..., 345 (PASCAL3D+'s 24-view AVP binning).
``within_30``
    ``err <= 30`` (often called Acc_pi/6).
``median_error``, ``mean_error``
    Degrees.
``accurate``, ``nearby``, ``other``, ``opposite``
    The error modes of Redondo-Cabrera et al. as the paper uses them: nearby
    ``15 <= err <= 30``, other ``30 < err <= 165``, opposite ``err > 165``; ``accurate``
    (``err < 15``) completes the partition, so the four fractions sum to 1.

The protocol on meshes (:func:`evaluate_meshes`) renders turntables of meshes the model has not
seen and measures relative pose over pairs of views of the same object (same elevation) and
absolute pose gauged against a synthetic reference view of known azimuth (paper section 3.5),
each with the bin, Fourier and parabolic estimates of :mod:`orbitnet.metric`.

Layout: :mod:`~orbitnet.evaluate.reports` (the metrics above, tables, :class:`MeshEvaluation`),
:mod:`~orbitnet.evaluate.orbits` (:func:`evaluate_orbits`, for orbits of any source),
:mod:`~orbitnet.evaluate.mesh_protocol` (:func:`evaluate_meshes`, :func:`iter_test_views`) and
:mod:`~orbitnet.evaluate.dataset_protocol` (:func:`evaluate_dataset`, EPFL and PASCAL3D+),
:mod:`~orbitnet.evaluate.photo_protocol` (:func:`evaluate_photos`, a user's labelled crops) and
:mod:`~orbitnet.evaluate.provenance` (the split, background pool and model of a report),
:mod:`~orbitnet.evaluate.calibration` (``orbitnet calibrate``: the confidence of a model fitted on
the val families, :mod:`orbitnet.confidence`) and :mod:`~orbitnet.evaluate.confidence_plots` (the
risk-coverage plot). Every name is importable from ``orbitnet.evaluate`` itself, as it has always been.
"""

from __future__ import annotations

# (`X as X`: names of the lower layers that were importable from orbitnet.evaluate as a module, kept so.)
from ..metric import METHODS as METHODS
from ..metric import OrbitComparison as OrbitComparison
from ..metric import angular_error, bin_index
from ..metric import compare_orbits as compare_orbits
from ..metric import wrap_azimuth as wrap_azimuth
from ..metric import wrap_degrees as wrap_degrees
from ..pose import PoseEstimator as PoseEstimator
from ..reference import REFERENCE_CAR_SEED as REFERENCE_CAR_SEED
from ..reference import render_reference
from .dataset_protocol import evaluate_dataset
from .mesh_protocol import evaluate_meshes, iter_test_views
from .orbits import evaluate_orbits
from .photo_protocol import evaluate_photos
from .reports import REPORT_KEYS, MeshEvaluation, bin_accuracy, format_reports, pose_report

__all__ = [
    "evaluate_photos",
    "angular_error",
    "bin_index",
    "render_reference",
    "bin_accuracy",
    "pose_report",
    "format_reports",
    "evaluate_orbits",
    "evaluate_meshes",
    "evaluate_dataset",
    "iter_test_views",
    "MeshEvaluation",
    "REPORT_KEYS",
]
