"""Calibrating a model's confidence on the validation families (``orbitnet calibrate``).

:func:`calibrate_meshes` renders turntables of validation meshes under the mesh protocol
(:func:`orbitnet.evaluate.evaluate_meshes`: random continuous azimuths, the evaluation's
backgrounds, every pair of views of a mesh and elevation, every view against the synthetic
reference) and fits :func:`orbitnet.confidence.fit_calibration` to the scores and errors of the
Fourier estimates. Only meshes of the split file's ``val`` families are accepted: the test
families stay unseen by every choice made for a model, the training families are what it has
seen. :func:`write_calibrated_model` stores the result in a copy of the model file, weights
untouched.
"""

from __future__ import annotations

import datetime
import os
from pathlib import Path
from typing import Optional, Sequence, Tuple

from .. import checkpoints
from .._version import __version__
from ..checkpoints import (
    MODEL_FORMAT,
    checkpoint_path,
    is_training_checkpoint,
    load_model,
    read_file,
    save_checkpoint_atomic,
)
from ..confidence import Calibration, fit_calibration, weights_sha256
from ..constants import PAPER_ELEVATIONS
from ..io import find_meshes, sha256_file
from ..metric import angular_error
from ..pose import PoseEstimator
from ..splits import DEFAULT_SPLIT, Split, load_split
from .mesh_protocol import evaluate_meshes
from .reports import MeshEvaluation

__all__ = ["check_val_meshes", "calibrate_meshes", "write_calibrated_model"]


def check_val_meshes(paths: Sequence, split: Split) -> list:
    """The val members of ``paths``; ``ValueError`` naming every mesh of another split or of no family.

    Parameters
    ----------
    paths : sequence of mesh paths
    split : Split

    Returns
    -------
    list of str
        The member (``<source>/<name>``) of each mesh, in order.
    """
    members, bad = [], []
    for p in paths:
        is_path = isinstance(p, (str, os.PathLike))
        name = os.fspath(p) if is_path else repr(getattr(p, "name", p))  # in-memory meshes are in no family
        family = split.family_of_path(p, strict=False) if is_path else None
        if family is None:
            bad.append(f"{name} (no family of {split.name})")
        elif family.split != "val":
            bad.append(f"{name} ({family.name}, {family.split})")
        else:
            members.append(split.member_of_path(p))
    if bad:
        raise ValueError(
            f"calibration uses only meshes of the val families of {split.name} (the test families stay unseen, "
            f"the train families are what the model learnt), got {len(bad)} other mesh(es): {'; '.join(bad)}"
        )
    return members


def calibrate_meshes(
    estimator: PoseEstimator,
    meshes,
    *,
    split=DEFAULT_SPLIT,
    backgrounds=None,
    elevations: Sequence[float] = PAPER_ELEVATIONS,
    views: int = 36,
    pairs: Optional[int] = None,
    seed: int = 0,
    bins: int = 20,
    renderer=None,
    up: str = "auto",
    forward: str = "auto",
) -> Tuple[Calibration, MeshEvaluation]:
    """Fit the confidence calibration of ``estimator``'s model on renders of validation meshes.

    Parameters
    ----------
    estimator : PoseEstimator
    meshes : folder or sequence of mesh paths
        Meshes of the ``val`` families of ``split`` only (:func:`check_val_meshes`).
    split : split name, path or Split
        The split file (default ``cars-v1``); its name and SHA-256 are recorded.
    backgrounds, elevations, views, pairs, seed, renderer, up, forward
        As in :func:`orbitnet.evaluate.evaluate_meshes`.
    bins : int
        Knots of each map (:func:`orbitnet.confidence.fit_isotonic`).

    Returns
    -------
    calibration : Calibration
        Fitted to the Fourier estimates of both tasks, with its provenance (weights, split,
        meshes, pool, protocol, date).
    result : MeshEvaluation
        The evaluation it was fitted on, its confidence from the new calibration (in-sample).
    """
    s = split if isinstance(split, Split) else load_split(split)
    sources = list(find_meshes(meshes)) if isinstance(meshes, (str, os.PathLike)) else list(meshes)
    members = check_val_meshes(sources, s)
    result = evaluate_meshes(
        estimator,
        sources,
        elevations=elevations,
        backgrounds=backgrounds,
        renderer=renderer,
        views=views,
        pairs=pairs,
        seed=seed,
        up=up,
        forward=forward,
        split=s,
    )
    samples = {
        task: {"score": data["score"], "error": angular_error(data["fourier"], data["true"])}
        for task, data in (("relative", result.relative), ("absolute", result.absolute))
    }
    calibration = fit_calibration(
        samples,
        bins=bins,
        weights_sha256=weights_sha256(estimator.model.state_dict()),
        estimate="fourier",
        score="log(A / K), A the orbit metric's amplitude: log |f_pose(a)| + log |f_pose(b)|",
        split={"name": s.name, "sha256": s.sha256},
        meshes=members,
        families=sorted({s.family_of(m).name for m in members}),
        backgrounds=result.protocol["backgrounds"],
        elevations=[float(e) for e in result.protocol["elevations"]],
        views=int(views),
        pairs=result.protocol["pairs_per_orbit"],
        seed=int(seed),
        date=datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        orbitnet_version=__version__,
    )
    return calibration, result.add_confidence(calibration)


def write_calibrated_model(model, calibration: Calibration, out) -> Path:
    """A copy of the model file ``model`` (``None``: the shipped one) with ``calibration`` stored in it.

    The weights and every other entry are the file's own, byte for byte; the calibration is
    plain data under ``"calibration"`` (replacing an earlier one) with the source file's SHA-256.
    Written atomically; ``out`` may be ``model`` itself.

    Raises
    ------
    ValueError
        When ``model`` is not a model file (a training checkpoint: export it first), when the
        calibration was fitted for other weights, or when ``out`` is a folder or a training checkpoint.
    """
    src = Path(checkpoints.DEFAULT_MODEL) if model is None else checkpoint_path(model)
    state = read_file(src)
    if not isinstance(state, dict) or state.get("format") != MODEL_FORMAT:
        raise ValueError(
            f"{os.fspath(src)}: not a model file ({MODEL_FORMAT}); write one with `orbitnet export RUN MODEL.pt` "
            "and calibrate that"
        )
    if calibration.weights != weights_sha256(load_model(src, "cpu").state_dict()):
        raise ValueError(f"{os.fspath(src)}: the calibration was fitted for other weights than this file's")
    out = Path(out)
    if out.is_dir():
        raise ValueError(f"{os.fspath(out)}: is a folder; give the model file to write")
    if out.exists() and is_training_checkpoint(out):
        raise ValueError(f"{os.fspath(out)}: will not overwrite a training checkpoint")
    entry = calibration.to_dict()
    entry["model_file_sha256"] = sha256_file(src)
    return save_checkpoint_atomic({**state, "calibration": entry}, out)
