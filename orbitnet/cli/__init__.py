"""The ``orbitnet`` command line: ``orbitnet <command> --help`` explains each command.

One module per command group, sharing the parent parsers and argument types of
:mod:`orbitnet.cli.common`:

* :mod:`orbitnet.cli.render`: ``info``, ``render``, ``demo`` (the renderer);
* :mod:`orbitnet.cli.data`: ``data torcs``, ``data trigger`` (fetching meshes);
* :mod:`orbitnet.cli.train`: ``train`` (options generated from ``TrainConfig``), ``export``;
* :mod:`orbitnet.cli.pose`: ``compare``, ``pose`` (the network on images);
* :mod:`orbitnet.cli.eval`: ``eval``;
* :mod:`orbitnet.cli.calibrate`: ``calibrate`` (the confidence of a model, fitted on the val families).

``--gl-device N`` is the EGL device and ``--device`` the torch device in every command. Building
the parser and ``--help`` import neither torch nor the renderer.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from typing import Any

from .._version import __version__
from ..constants import MESH_SUFFIXES
from .calibrate import add_calibrate_parser
from .common import LazyParser
from .data import add_data_parser
from .eval import add_eval_parser
from .pose import COMPARE_CHUNK, ORBIT_PLOT_THUMBNAILS, add_pose_parsers
from .render import DEMO_AZIMUTHS, DEMO_CAR_SEED, add_render_parsers
from .train import add_train_parsers

__all__ = [
    "main",
    "build_parser",
    "DEMO_CAR_SEED",
    "DEMO_AZIMUTHS",
    "COMPARE_CHUNK",
    "ORBIT_PLOT_THUMBNAILS",
    "MESH_SUFFIXES",
    "TRAIN_HELP_DEFAULTS",
]


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``orbitnet`` and all its commands (``train``'s options are added on first use)."""
    parser = LazyParser(
        prog="orbitnet",
        description="Estimate small differences in car pose from generated orbits (BMVC 2018), "
        "with a headless batched orbit renderer.",
        epilog="Conventions: z up, car front +x; azimuth counter-clockwise seen from above, degrees; "
        "at azimuth 0 the camera faces the car's front. --gl-device N is the EGL device, "
        "--device the torch device.",
    )
    parser.add_argument("--version", action="version", version=f"orbitnet {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    add_render_parsers(sub)  # demo, render, info
    add_train_parsers(sub)  # train, export
    add_data_parser(sub)
    add_pose_parsers(sub)  # compare, pose
    add_eval_parser(sub)
    add_calibrate_parser(sub)
    return parser


_PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # orbitnet/


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """The CLI's warnings from orbitnet itself as one line; others as Python shows them."""
    if os.path.abspath(filename).startswith(_PACKAGE_DIR + os.sep):
        print(f"orbitnet: warning: {message}", file=sys.stderr if file is None else file)
    else:
        _previous_showwarning(message, category, filename, lineno, file, line)


_previous_showwarning = warnings.showwarning  # what main() found in place; restored after it


def _run(args) -> int:
    """``args.func(args)``, its errors as one ``orbitnet: error:`` line and an exit status."""
    from ..render import RenderError

    try:
        return int(args.func(args) or 0)
    except (ValueError, RenderError) as e:
        print(f"orbitnet: error: {e}", file=sys.stderr)
        return 2 if isinstance(e, ValueError) else 1
    except OSError as e:  # a file that cannot be read or written
        if isinstance(e, BrokenPipeError):  # output piped into `head` and the like
            sys.stderr.close()
            return 0
        print(f"orbitnet: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("orbitnet: interrupted", file=sys.stderr)
        return 130
    except RuntimeError as e:
        # A TrainingError can only come from orbitnet.train once imported (torch is heavy;
        # the commands that do not train never import it).
        train = sys.modules.get("orbitnet.train")
        if train is None or not isinstance(e, train.TrainingError):
            raise
        print(f"orbitnet: error: {e}", file=sys.stderr)
        return 1


def main(argv: list[str] | None = None) -> int:
    """Run ``orbitnet`` with ``argv`` (default: ``sys.argv[1:]``); the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    if getattr(args, "azimuths", 1) < 1:
        parser.error(f"--azimuths must be at least 1, got {args.azimuths}")
    global _previous_showwarning
    _previous_showwarning = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        return _run(args)
    finally:
        warnings.showwarning = _previous_showwarning


def __getattr__(name: str) -> Any:
    if name == "TRAIN_HELP_DEFAULTS":  # derived from TrainConfig on demand (its package imports torch)
        from .train import train_help_defaults

        return train_help_defaults()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


if __name__ == "__main__":
    sys.exit(main())
