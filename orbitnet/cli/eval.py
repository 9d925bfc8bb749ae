"""``orbitnet eval``: relative and absolute pose on rendered meshes or on EPFL / PASCAL3D+ photographs."""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

from ..constants import PAPER_ELEVATIONS
from ..splits import DEFAULT_SPLIT
from .common import (
    axes_parent,
    check_output_file,
    check_writable,
    int_list,
    load_estimator,
    model_parent,
    parse_elevations,
    positive_int,
    renderer_parent,
)

__all__ = ["add_eval_parser"]


def _check_outputs(args) -> None:
    """Refuse unwritable --json / --plots paths before the evaluation, not after it."""
    if args.json:
        check_output_file("--json", args.json, f"the file to write (e.g. {Path(args.json) / 'eval.json'})")
    if args.csv:
        check_output_file("--csv", args.csv, f"the file to write (e.g. {Path(args.csv) / 'estimates.csv'})")
    if args.plots:
        d = Path(args.plots)
        if d.exists() and not d.is_dir():
            raise ValueError(f"--plots {args.plots}: is a file; give a folder to write the plots into")
        check_writable("--plots", args.plots, d)


def _protocol(args) -> dict:
    """The options every protocol takes: the synthetic reference, pairs, seed and mesh axes."""
    return {name: getattr(args, name) for name in ("reference", "reference_azimuth", "pairs", "seed", "up", "forward")}


def _eval_meshes(args, est, renderer, where: str):
    """``--meshes``: turntables of held-out meshes; (result, how the pairs are grouped)."""
    from ..evaluate import evaluate_meshes
    from ..evaluate.provenance import describe_backgrounds, open_background_pool
    from ..io import find_meshes

    meshes = find_meshes(args.meshes)
    backgrounds = open_background_pool(args.backgrounds)
    print(
        f"orbitnet eval: {len(meshes)} meshes, elevations "
        f"{', '.join(f'{e:g}' for e in args.elevations)}, {args.views} views each, backgrounds: "
        f"{describe_backgrounds(backgrounds)}; {where}",
        file=sys.stderr,
    )
    result = evaluate_meshes(
        est,
        meshes,
        elevations=args.elevations,
        backgrounds=backgrounds,
        renderer=renderer,
        views=args.views,
        split=args.families,
        **_protocol(args),
    )
    return result, "views of the same mesh and elevation"


def _eval_photos(args, est, renderer, where: str):
    """``--photos``: a folder of labelled crops (labels.csv); (result, how the pairs are grouped)."""
    from ..evaluate.photo_protocol import evaluate_photos

    print(f"orbitnet eval: labelled photographs in {args.photos}; {where}", file=sys.stderr)
    result = evaluate_photos(
        est,
        args.photos,
        renderer,
        **_protocol(args),
    )
    return result, "photos of the same object"


def _eval_dataset(args, est, renderer, where: str):
    """``--epfl`` / ``--pascal3d``: the paper's benchmark photographs; (result, how pairs are grouped)."""
    from ..datasets import EPFLCars, Pascal3DCars
    from ..evaluate import evaluate_dataset

    if args.epfl is not None:
        split = args.split
        if split not in ("train", "test", "all"):
            split = int_list(split, "--split")
        dataset = EPFLCars(args.epfl, split=split)
        grouping = "frames of the same EPFL sequence"
    else:
        dataset = Pascal3DCars(args.pascal3d, subset=args.subset, split=args.pascal3d_split)
        grouping = ""
    print(
        f"orbitnet eval: {type(dataset).__name__} {len(dataset)} images from {args.epfl or args.pascal3d}; {where}",
        file=sys.stderr,
    )
    result = evaluate_dataset(
        est,
        dataset,
        renderer,
        reference_elevation=args.reference_elevation,
        detections=args.detections,
        **_protocol(args),
    )
    if args.epfl is not None and len(result.protocol["meshes"]) > 1:
        result.add_intervals(result.protocol["meshes"], unit="EPFL sequences (one car each)", seed=args.seed)
    return result, grouping


def _write_plots(args, est, result) -> None:
    from .. import plots
    from ..evaluate import angular_error

    out = Path(args.plots)
    v = result.views
    written = [
        plots.plot_orbit(
            out / "orbit.png",
            v["f_pose"],
            v["images"],
            v["azimuths"],
            K=est.K,
            title=f"latent orbit: {Path(v['mesh']).name}, elevation {v['elevation']:g}",
        )
    ]
    for task, data in (("relative", result.relative), ("absolute", result.absolute)):
        if not data:
            continue
        errors = {m: angular_error(data[m], data["true"]) for m in ("bin", "fourier")}
        written.append(plots.plot_error_histogram(out / f"errors_{task}.png", errors, title=f"{task} pose errors"))
        written.append(
            plots.plot_polar_confusion(
                out / f"confusion_{task}.png", data["true"], data["fourier"], title=f"{task} pose (Fourier estimate)"
            )
        )
    if result.confidence.get("risk_coverage"):
        from ..evaluate.confidence_plots import plot_risk_coverage

        written.append(plot_risk_coverage(out / "risk_coverage.png", result))
    print(f"plots -> {', '.join(written)}")


#: The columns of ``orbitnet eval --csv``: one row per estimate.
ESTIMATE_COLUMNS = (
    "task",
    "mesh",
    "elevation",
    "true",
    "bin",
    "fourier",
    "parabolic",
    "score",
    "confidence",
    "p_flip",
    "likely_flip",
)


def _write_estimates_csv(path: str, result) -> str:
    """``--csv``: every estimate, absolute first, with its score and confidence (empty uncalibrated)."""
    import csv

    import numpy as np

    from ..io import atomic_write

    names = result.protocol["meshes"]
    with atomic_write(path, newline="") as f:
        w = csv.writer(f)
        w.writerow(ESTIMATE_COLUMNS)
        for task, data in (("absolute", result.absolute), ("relative", result.relative)):
            if not data:
                continue
            n = data["true"].size
            mesh = data.get("mesh", np.full(n, -1))
            elevation = data.get("elevation", np.full(n, np.nan))
            calibrated = "confidence" in data and bool(np.isfinite(data["confidence"]).all())
            for i in range(n):
                conf = (
                    [f"{data['confidence'][i]:.4f}", f"{data['p_flip'][i]:.4f}", int(data["likely_flip"][i])]
                    if calibrated
                    else ["", "", ""]
                )
                w.writerow(
                    [task, names[mesh[i]] if mesh[i] >= 0 else "", f"{elevation[i]:g}"]
                    + [f"{data[k][i]:.4f}" for k in ("true", "bin", "fourier", "parabolic", "score")]
                    + conf
                )
    return str(Path(path))


def _print_summary(result, grouping: str) -> None:
    """What was measured (absolute pose first, the paper's metric), the tables, and per mesh."""
    p = result.protocol
    relative = f"; relative pose: {p['relative_pairs']} pairs of {grouping}" if p["relative_pairs"] else ""
    print(
        f"absolute pose: {p['absolute_views']} views gauged against the synthetic reference "
        f"{p['reference']['mesh']} at {p['reference']['azimuth']:g} degrees{relative}"
    )
    for figure in p.get("headline", ()):  # EPFL and PASCAL3D+: the paper's figures, labelled, absolute first
        print(f"{figure['label']}: {100 * figure['value']:.1f}%")
    print(result.table())
    if len(p["meshes"]) > 1:
        print()
        print(result.per_mesh_table(task="relative" if p["relative_pairs"] else "absolute"))


def _json_report(args, result) -> dict:
    """The JSON report: the evaluation's, with the model's and orbitnet's provenance."""
    from .._version import __version__
    from ..evaluate.provenance import model_provenance

    doc = result.to_json()
    doc["checkpoint"] = str(args.checkpoint) if args.checkpoint else "shipped model"
    doc["model"] = model_provenance(args.checkpoint)
    doc["orbitnet_version"] = __version__
    return doc


def _cmd_eval(args) -> int:
    _check_outputs(args)
    est = load_estimator(args)
    if est is None:
        return 1
    if args.meshes is not None:  # a missing background pool is refused before any rendering
        from ..evaluate.provenance import open_background_pool

        open_background_pool(args.backgrounds)
    from ..io import atomic_write
    from ..render import Renderer

    renderer = Renderer(size=est.image_size, backend=args.backend, device=args.gl_device)
    info = renderer.info()
    where = f"renderer {info['backend']} ({info['gl_renderer']}); model K={est.K} on {est.device}"
    with warnings.catch_warnings():
        warnings.simplefilter("always")  # every skipped mesh, shown as it comes (the CLI's one-line hook)
        run = _eval_meshes if args.meshes is not None else _eval_photos if args.photos is not None else _eval_dataset
        result, grouping = run(args, est, renderer, where)
    _print_summary(result, grouping)
    if args.json:
        doc = _json_report(args, result)
        with atomic_write(args.json) as f:  # whole or not at all; makes the folder
            f.write(json.dumps(doc, indent=2) + "\n")
        print(f"report -> {args.json}")
    if args.csv:
        print(f"estimates -> {_write_estimates_csv(args.csv, result)}")
    if args.plots:
        _write_plots(args, est, result)
    return 0


def _add_source_options(p) -> None:
    """What ``eval`` evaluates on: held-out meshes, or the EPFL / PASCAL3D+ photographs and their options."""
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument(
        "--meshes", metavar="DIR", help="folder of held-out meshes (any format assimp reads; ShapeNetCore trees work)"
    )
    src.add_argument("--epfl", metavar="ROOT", help="an EPFL Multi-View Car folder (holding tripod-seq.txt)")
    src.add_argument("--pascal3d", metavar="ROOT", help="a PASCAL3D+ folder (Annotations/, Images/)")
    src.add_argument(
        "--photos",
        metavar="DIR",
        help="a folder of labelled crops, one car each: labels.csv (image,object,azimuth[,elevation]), "
        "as `orbitnet train --real` reads it",
    )
    p.add_argument(
        "--families",
        default=DEFAULT_SPLIT,
        metavar="SPLIT",
        help="split file whose body families group --meshes into cars for the intervals, and name "
        "each mesh's split in the report (default cars-v1)",
    )
    p.add_argument(
        "--split", default="test", help="EPFL sequences: test (11-20, default), train (1-10), all, or a comma list"
    )
    p.add_argument(
        "--subset",
        default="car_pascal",
        choices=("car_pascal", "car_imagenet"),
        help="PASCAL3D+ subset: car_pascal (default) or car_imagenet",
    )
    p.add_argument(
        "--pascal3d-split",
        default="val",
        choices=("val", "train", "all"),
        help="PASCAL3D+ images: VOC 2012's car_val.txt (default, as the paper and Render for CNN report), "
        "car_train.txt, or every record",
    )
    p.add_argument(
        "--detections",
        metavar="CSV",
        help="PASCAL3D+: a detections file (image_id,x1,y1,x2,y2,score per line; docs/datasets.md) for AVP-24",
    )
    p.add_argument(
        "--reference-elevation",
        type=float,
        default=10.0,
        metavar="DEG",
        help="elevation of the reference view for photographs without one (EPFL; default 10)",
    )


def add_eval_parser(sub) -> None:
    """``eval`` on the subcommand action ``sub``."""
    p = sub.add_parser(
        "eval",
        parents=[model_parent(), renderer_parent(), axes_parent()],
        help="evaluate relative and absolute pose on rendered meshes or on EPFL / PASCAL3D+ photographs",
        description="Render turntables of meshes the model has not seen (random continuous "
        "azimuths, the evaluation's own background photographs) and report absolute pose "
        "gauged against a synthetic reference (the paper's metric) and relative pose over "
        "pairs of views of the same mesh: accuracy-36, within 5 degrees, 24-bin accuracy, "
        "within 30 degrees, median error and the error modes (nearby, other, opposite), "
        "the headline figures with 95% bootstrap intervals over cars (body families of "
        "--families). With --photos, the same on a folder of labelled crops (intervals over "
        "objects); with --epfl or --pascal3d, on the paper's benchmark photographs "
        "(relative pose within each EPFL test sequence; absolute pose of every "
        "image: PASCAL3D+'s 24-bin viewpoint accuracy is acc-24).",
    )
    _add_source_options(p)
    p.add_argument(
        "--elevations",
        type=parse_elevations,
        default=list(PAPER_ELEVATIONS),
        metavar="LIST",
        help="START:STOP[:STEP] or a comma list (default: -10:50:10)",
    )
    p.add_argument(
        "--backgrounds",
        default="eval",
        metavar="DIR",
        help="photographs behind the test views: 'eval' (the default: the evaluation's own pool "
        "debian-wallpapers-v1, disjoint from training's, from $ORBITNET_EVAL_BACKGROUNDS or "
        "~/.cache/orbitnet/debian-wallpapers-v1; `orbitnet data backgrounds DIR` fetches it), a "
        "folder, 'skimage' (scikit-image's photographs: training's pool, not disjoint) or 'none' (black)",
    )
    p.add_argument(
        "--views",
        type=positive_int,
        default=36,
        metavar="N",
        help="views per mesh and elevation, at random azimuths (default 36)",
    )
    p.add_argument(
        "--pairs",
        type=positive_int,
        default=None,
        metavar="N",
        help="at most N pairs per mesh and elevation (default: all)",
    )
    p.add_argument(
        "--reference",
        metavar="MESH",
        help="mesh of the synthetic reference view for absolute pose (default: a procedural car)",
    )
    p.add_argument(
        "--reference-azimuth",
        type=float,
        default=0.0,
        metavar="DEG",
        help="azimuth of the reference view (default 0: facing its front)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of azimuths, backgrounds and pairs (default 0)")
    p.add_argument(
        "--json", metavar="OUT", help="write protocol and reports as JSON (with the confidence's risk-coverage)"
    )
    p.add_argument(
        "--csv",
        metavar="OUT.csv",
        help="write every estimate: task, mesh, elevation, true, bin, fourier, parabolic, score, "
        "confidence, p_flip, likely_flip (the confidence columns empty without a calibration)",
    )
    p.add_argument("--plots", metavar="DIR", help="write orbit, error-histogram, confusion and risk-coverage plots")
    p.set_defaults(func=_cmd_eval)
