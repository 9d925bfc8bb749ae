"""``orbitnet calibrate``: fit a model's confidence on the validation families and store it in a model file."""

from __future__ import annotations

import argparse
import sys
import textwrap
import warnings

from ..constants import PAPER_ELEVATIONS
from ..splits import DEFAULT_SPLIT
from .common import axes_parent, check_output_file, parse_elevations, positive_int, renderer_parent, torch_device_of

__all__ = ["add_calibrate_parser"]


def _print_reliability(calibration) -> None:
    """Predicted against observed on the fitting renders, per task (in-sample)."""
    for task, m in calibration.maps.items():
        print(
            f"{task}: {m['n']} estimates, {100 * m['accurate_rate']:.1f}% within 15°, "
            f"{100 * m['flip_rate']:.1f}% flips; P(flip) from {100 * min(m['flip']['y']):.1f}% to "
            f"{100 * max(m['flip']['y']):.1f}%"
        )
        print("  confidence P(error <= 15°), deciles: predicted / observed")
        print("  " + "  ".join(f"{100 * r['predicted']:.0f}/{100 * r['observed']:.0f}" for r in m["reliability"]))


def _cmd_calibrate(args) -> int:
    from ..checkpoints import CheckpointError
    from ..evaluate.calibration import calibrate_meshes, check_val_meshes, write_calibrated_model
    from ..evaluate.provenance import describe_backgrounds, open_background_pool
    from ..io import find_meshes
    from ..pose import PoseEstimator
    from ..render import Renderer
    from ..splits import load_split

    check_output_file("-o", args.out, "the model file to write (e.g. calibrated.pt)")
    split = load_split(args.families)
    meshes = find_meshes(args.meshes)
    check_val_meshes(meshes, split)  # before the model loads and anything renders
    backgrounds = open_background_pool(args.backgrounds)
    try:
        est = PoseEstimator.from_checkpoint(args.model, device=torch_device_of(args), calibration=None)
    except CheckpointError as e:
        print(f"orbitnet: error: {e}", file=sys.stderr)
        return 1
    renderer = Renderer(size=est.image_size, backend=args.backend, device=args.gl_device)
    print(
        f"orbitnet calibrate: {len(meshes)} val meshes of {split.name}, elevations "
        f"{', '.join(f'{e:g}' for e in args.elevations)}, {args.views} views each, backgrounds: "
        f"{describe_backgrounds(backgrounds)}",
        file=sys.stderr,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        calibration, result = calibrate_meshes(
            est,
            meshes,
            split=split,
            backgrounds=backgrounds,
            elevations=args.elevations,
            views=args.views,
            pairs=args.pairs,
            seed=args.seed,
            bins=args.bins,
            renderer=renderer,
            up=args.up,
            forward=args.forward,
        )
    _print_reliability(calibration)
    print(result.confidence_table())
    out = write_calibrated_model(args.model, calibration, args.out)
    print(f"calibrated model -> {out} (weights unchanged; sha256 {calibration.weights[:12]}...)")
    return 0


def add_calibrate_parser(sub) -> None:
    """``calibrate`` on the subcommand action ``sub``."""
    p = sub.add_parser(
        "calibrate",
        parents=[renderer_parent(), axes_parent()],
        help="calibrate a model's confidence on the validation families",
        description=textwrap.fill(
            "Render turntables of the validation meshes (as `orbitnet eval` does: random "
            "azimuths, the evaluation's own backgrounds), score every estimate by the orbit "
            "metric's amplitude and fit, per task (relative pairs, absolute against the "
            "synthetic reference), monotone maps to P(error <= 15 degrees) and P(front/back flip). "
            "Writes a copy of MODEL with the calibration stored in it (plain data, weights "
            "unchanged), with the split's hash, the pool and the date. Meshes of the train or "
            "test families, or of no family of the split, are refused.",
            80,
        ),
        epilog="example:\n  orbitnet calibrate orbitnet/models/default.pt --meshes VAL -o calibrated.pt",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("model", metavar="MODEL", help="a model file (`orbitnet export`), e.g. orbitnet/models/default.pt")
    p.add_argument("--meshes", required=True, metavar="DIR", help="folder of the val families' meshes")
    p.add_argument("-o", "--out", required=True, metavar="OUT.pt", help="the calibrated model file to write")
    p.add_argument(
        "--families", default=DEFAULT_SPLIT, metavar="SPLIT", help="split file of the val families (default cars-v1)"
    )
    p.add_argument(
        "--backgrounds",
        default="eval",
        metavar="DIR",
        help="photographs behind the views, as in `orbitnet eval` (default: its own pool debian-wallpapers-v1)",
    )
    p.add_argument(
        "--elevations",
        type=parse_elevations,
        default=list(PAPER_ELEVATIONS),
        metavar="LIST",
        help="START:STOP[:STEP] or a comma list (default: -10:50:10)",
    )
    p.add_argument("--views", type=positive_int, default=36, metavar="N", help="views per mesh and elevation")
    p.add_argument("--pairs", type=positive_int, default=None, metavar="N", help="at most N pairs per orbit")
    p.add_argument("--bins", type=positive_int, default=20, metavar="N", help="knots of each map (default 20)")
    p.add_argument("--seed", type=int, default=0, help="seed of azimuths, backgrounds and pairs (default 0)")
    p.add_argument(
        "--device", default="auto", metavar="DEV", help="auto, cpu, cuda or cuda:N for the network (default: auto)"
    )
    p.set_defaults(func=_cmd_calibrate)
