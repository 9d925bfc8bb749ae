"""``orbitnet train`` and ``orbitnet export``.

The options of ``orbitnet train`` and their defaults come from the fields of
:class:`orbitnet.train.config.TrainConfig`: each field that the command exposes carries its help
text, group and checks in its ``metadata``; the few options that are not fields (``--live-render``,
``--resume``, ``--no-val``) are added here. The options are added when the ``train`` parser is
first used (see :class:`orbitnet.cli.common.LazyParser`), so the other commands never import
``orbitnet.train``.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import textwrap
import typing
from pathlib import Path
from typing import Optional

from .common import int_at_least, parse_elevations

__all__ = ["add_train_parsers", "train_fields", "option_name", "default_text", "train_help_defaults"]

#: Sections of ``orbitnet train --help``, in order (the ``group`` of each field's metadata).
GROUPS = ("data", "training", "validation", "run folder")

_DESCRIPTION = textwrap.fill(
    "Train the orbit generator (paper section 3.3): RMSProp, learning rate decayed "
    "x0.95 every 10k steps, loss weights (100, 1, 3) in stage 1 and (100, 1, 5) in "
    "stage 2. Writes RUN_DIR/last.pt and periodic step_XXXXXXX.pt checkpoints, "
    "metrics.csv, TensorBoard events (tb/) and plots/ (loss curves; input / target / "
    "reconstruction sheets). Ctrl-C or SIGTERM finishes the step, saves a checkpoint "
    "and exits with status 130 / 143. Without --resume, an option left out takes the "
    "default shown; with --resume, the run's own value.",
    88,
)
_EPILOG = (
    "examples:\n"
    "  orbitnet train --live-render --steps 15000 --out runs/cars\n"
    "  orbitnet train --resume runs/cars --steps 30000\n"
    "  orbitnet train --resume runs/cars --real photos/ --steps 40000   "
    "(stage 2 from where the run stands)\n"
    "  torchrun --nproc_per_node=2 -m orbitnet train --live-render --out runs/ddp\n"
    "\nUnder torchrun every process renders its own pairs: --batch-size is per "
    "process."
)


# -- options from TrainConfig's fields --------------------------------------------------------


def train_fields() -> list:
    """The fields of :class:`~orbitnet.train.config.TrainConfig` that ``orbitnet train`` exposes."""
    from ..train.config import TrainConfig

    return [f for f in dataclasses.fields(TrainConfig) if "help" in f.metadata]


def option_name(f: dataclasses.Field) -> str:
    """The option of a field: its ``flag`` (``--no-plots``) or ``--`` + its name with ``-`` for ``_``."""
    return f.metadata.get("flag") or "--" + f.name.replace("_", "-")


def default_text(f: dataclasses.Field) -> Optional[str]:
    """How ``--help`` shows a field's default (None: not shown)."""
    if "default_text" in f.metadata:
        return f.metadata["default_text"]
    value = f.default
    if value is None:
        return None
    if isinstance(value, tuple):  # elevations, in the syntax the option takes
        steps = {round(b - a, 9) for a, b in zip(value, value[1:])}
        if len(value) > 2 and len(steps) == 1 and steps.pop() > 0:
            return f"{value[0]:g}:{value[-1]:g}:{value[1] - value[0]:g}"
        return ",".join(f"{v:g}" for v in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def train_help_defaults() -> dict:
    """Field name -> default of the exposed fields that have one (what ``--help`` shows)."""
    return {f.name: f.default for f in train_fields() if f.default is not None and "flag" not in f.metadata}


def _help(f: dataclasses.Field) -> str:
    text, shown = f.metadata["help"], default_text(f)
    if "flag" in f.metadata or shown is None:
        pass
    elif "{default}" in text:
        text = text.format(default=shown)
    else:
        text = f"{text} (default: {shown})"
    return text.replace("%", "%%")  # argparse %-formats help strings


def _type(f: dataclasses.Field):
    """The argparse type of a field, from its annotation (``Optional[X]`` as ``X``) and ``min``."""
    from ..train.config import TrainConfig

    hint = typing.get_type_hints(TrainConfig)[f.name]
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    if typing.get_origin(hint) is typing.Union:
        hint = args[0]
    if typing.get_origin(hint) is tuple:
        return parse_elevations
    if hint is int:
        return int_at_least(f.metadata["min"]) if "min" in f.metadata else int
    return hint  # float or str


def _add_field(g, f: dataclasses.Field) -> None:
    m = f.metadata
    if "flag" in m:  # a boolean switched off by its flag
        g.add_argument(m["flag"], dest=f.name, action="store_const", const=False, default=None, help=_help(f))
        return
    # A field with a ``const`` may be given without a value (``--init`` alone).
    optional = {"nargs": "?", "const": m["const"]} if "const" in m else {}
    g.add_argument(
        option_name(f),
        dest=f.name,
        type=_type(f),
        default=None,
        metavar=m.get("metavar"),
        choices=m.get("choices"),
        help=_help(f),
        **optional,
    )


def _add_train_options(p: argparse.ArgumentParser) -> None:
    """The options of ``orbitnet train``: one per exposed TrainConfig field, grouped, and the others."""
    groups = {name: p.add_argument_group(name) for name in GROUPS}
    source = groups["data"].add_mutually_exclusive_group()
    source.add_argument(
        "--live-render", action="store_true", help="render training pairs on demand (the default source)"
    )
    exclusive = {"source": source}
    # Section by section, as --help shows them; a field of an exclusive group next to its group's
    # other options (so that the usage line shows [--live-render | --dataset DIR]).
    ordered = sorted(train_fields(), key=lambda f: (GROUPS.index(f.metadata["group"]), "exclusive" not in f.metadata))
    for f in ordered:
        g = groups[f.metadata["group"]]
        _add_field(exclusive.get(f.metadata.get("exclusive"), g), f)
        if f.name == "val_meshes":
            g.add_argument(
                "--no-val",
                dest="no_val",
                action="store_true",
                help="no validation (on --resume: stop validating, e.g. when the run's "
                "--val-meshes folder has moved; its history stays in the checkpoint)",
            )
        elif f.name == "out":
            g.add_argument(
                "--resume",
                metavar="RUN_DIR",
                help="continue the run in RUN_DIR (or from a checkpoint file) exactly where it "
                "stopped, in its own folder (--out may only name that folder); --steps, "
                "--workers, the data folders (--meshes, --dataset, --backgrounds, --real), "
                "--shape-jitter, --color-shuffle, --lr, --stage2-start, the validation "
                "options, --device, --memory-format, --compile and the logging periods may change "
                "(e.g. to go on with new meshes), the rest is the run's; excludes --init",
            )


# -- orbitnet train ----------------------------------------------------------------------------


def _given(args) -> dict:
    """The TrainConfig fields the command line gave (None: not given, so a resumed run keeps its own)."""
    names = {f.name for f in train_fields()}
    given = {k: v for k, v in vars(args).items() if k in names and v is not None}
    if args.no_val:
        if args.val_meshes is not None:
            raise ValueError("--no-val and --val-meshes exclude each other")
        given["val_meshes"] = None
    return given


def _make_trainer(args, given: dict):
    from ..checkpoints import checkpoint_path
    from ..train import TrainConfig, Trainer

    if args.resume is not None:
        if args.init is not None:
            raise ValueError(
                "--init and --resume exclude each other: --resume continues a run from its own "
                "checkpoint, --init starts a new run from a model file's weights"
            )
        resume = Path(args.resume)
        folder = resume.parent if resume.is_file() else resume  # where the run goes on (checkpoint_path's rule)
        if args.out is not None and Path(args.out).resolve() != folder.resolve():
            raise ValueError(
                f"--out and --resume exclude each other: a resumed run continues in its own "
                f"folder ({os.fspath(folder)}), and --out {args.out} names another"
            )
        checkpoint_path(resume)  # a clear error for a wrong folder, before any set-up
        given.pop("out", None)
        if args.live_render:
            given["dataset"] = None
        return Trainer.from_checkpoint(args.resume, **given)
    if given.get("real") is not None and "stage" not in given and "stage2_start" not in given:
        given["stage"] = 2  # --real alone: stage 2 from the start
    config = TrainConfig(**given)
    if (Path(config.out) / "last.pt").exists():
        raise ValueError(
            f"{config.out!r} already holds a run (last.pt): continue it with "
            f"--resume {config.out}, or choose another --out"
        )
    return Trainer(config)


def _as_option_error(e: ValueError) -> ValueError:
    """TrainConfig speaks of fields; the user typed options: ``mesh_share must`` -> ``--mesh-share must``."""
    options = {f.name: option_name(f) for f in train_fields()}
    field = str(e).split(" ", 1)[0]
    if field not in options:
        return e
    text = str(e).replace(" is None in the run being resumed", " is not set in the run being resumed")
    return ValueError(f"{options[field]}{text[len(field) :]}")


def _describe(trainer) -> None:
    """The run's one-line summary (and the renderer's, without workers) on stderr."""
    cfg, mcfg = trainer.config, trainer.model.config
    if cfg.dataset:
        source = f"static dataset {cfg.dataset}"
    elif cfg.meshes and cfg.procedural:
        source = f"live rendering of {cfg.meshes} ({cfg.mesh_share:.0%} of pairs) and {cfg.procedural} procedural cars"
    else:
        source = f"live rendering of {cfg.meshes or 'the built-in procedural cars'}"
    if cfg.shape_jitter and not cfg.dataset:
        source += f", proportions jittered by up to {cfg.shape_jitter:.0%}"
    if cfg.color_shuffle and not cfg.dataset:
        source += f", colours shuffled in {cfg.color_shuffle:.0%} of pairs"
    views = mcfg.decode_views or mcfg.K
    if trainer.init_source is not None:
        init = trainer.init_source
        source += f"; weights from {init['path']} (step {init['step']}, sha256 {init['sha256'][:12]})"
    print(
        f"orbitnet train: {source}; {trainer.dist.world_size} process(es) on "
        f"{trainer.device}; network {list(mcfg.conv_widths)} decoding {views} of "
        f"{mcfg.K} views; step {trainer.step} -> {cfg.steps}; run folder {cfg.out}",
        file=sys.stderr,
    )
    if cfg.workers == 0 and hasattr(trainer.data, "renderer_info"):
        # Only without workers: a GL library initialised here before the workers fork
        # would be unusable in them.
        info = trainer.data.renderer_info()
        print(f"renderer: {info['backend']} {info.get('device') or ''} | {info['gl_renderer']}", file=sys.stderr)


def _report(result, cfg) -> None:
    """How the run ended, and how to go on, on stderr."""
    if result.stopped_by is not None:
        where = f"; checkpoint {result.checkpoint}" if result.checkpoint else ""
        print(
            f"orbitnet: stopped by {result.stopped_by} at step {result.step}{where}; "
            f"continue with: orbitnet train --resume {cfg.out}",
            file=sys.stderr,
        )
    elif result.checkpoint is None:
        print(
            f"orbitnet: the run in {cfg.out} is already at step {result.step} of "
            f"{cfg.steps}: give a larger --steps to train further",
            file=sys.stderr,
        )
    else:
        print(
            f"orbitnet: trained to step {result.step}; checkpoint {result.checkpoint}, "
            f"metrics {Path(cfg.out) / 'metrics.csv'}, plots {Path(cfg.out) / 'plots'}",
            file=sys.stderr,
        )


def _cmd_train(args) -> int:
    # Lazy: the other commands do not pay for importing torch, and the CLI loads without
    # orbitnet.data, which Trainer imports only to build its data sources.
    from ..train import exit_distributed

    given = _given(args)
    try:
        trainer = _make_trainer(args, given)
    except ValueError as e:
        error = _as_option_error(e)
        if error is e:
            raise
        raise error from None
    if trainer.dist.is_main:
        _describe(trainer)
    result = trainer.fit()
    if trainer.dist.is_main:
        _report(result, trainer.config)
    exit_distributed(result.exit_code)  # under torchrun, after success only: see its docstring
    return result.exit_code


# -- orbitnet export ---------------------------------------------------------------------------


def _cmd_export(args) -> int:
    from ..checkpoints import export_model

    path = export_model(args.run, args.output, note=args.note)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")
    if args.card:
        _write_card(path, args.card)
    return 0


def _write_card(model: str, output: str | None) -> None:
    from ..checkpoints import read_file
    from ..io import atomic_write
    from ..model_card import model_card

    path = Path(model)
    if not path.is_file():
        raise SystemExit(f"orbitnet card: {model}: no such model file")
    text = model_card(read_file(path), name=path.name)
    if output is None:
        print(text, end="")
        return
    with atomic_write(output) as f:
        f.write(text)
    print(f"wrote {output}")


def _cmd_card(args) -> int:
    _write_card(args.model, args.output)
    return 0


def add_train_parsers(sub) -> None:
    """``train`` (its options added on first use) and ``export`` on the subcommand action ``sub``."""
    p = sub.add_parser(
        "train",
        help="train the orbit generator on live-rendered (or static) orbits",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=_DESCRIPTION,
        epilog=_EPILOG,
        populate=_add_train_options,
    )
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser(
        "export",
        help="write the model of a training run alone, for inference",
        description="Write the weights and configurations of a training checkpoint "
        "without what only resuming needs (optimiser, RNG states, "
        "history): the file that PoseEstimator.from_checkpoint, "
        "`orbitnet compare` and `orbitnet eval` read. The shipped model "
        "is orbitnet/models/default.pt.",
    )
    p.add_argument("run", metavar="RUN", help="a run folder of `orbitnet train` or a checkpoint file")
    p.add_argument("-o", "--output", required=True, metavar="FILE", help="the model file to write")
    p.add_argument("--note", help="free text stored with the model, e.g. the training command")
    p.add_argument(
        "--card",
        metavar="FILE",
        help="also write the model card (Markdown: training meshes, licences, split hash, backgrounds, commit)",
    )
    p.set_defaults(func=_cmd_export)

    p = sub.add_parser(
        "card",
        help="print the model card of a model file",
        description="Print (or write) the model card of a model file: what it was trained on (every "
        "real mesh file with its SHA-256, body family and licence; the procedural family; the split "
        "file's hash; the background photographs), from the provenance `orbitnet export` stores.",
    )
    p.add_argument("model", metavar="MODEL", help="a model file of `orbitnet export` (or a checkpoint)")
    p.add_argument("-o", "--output", metavar="FILE", help="write the card to FILE instead of printing it")
    p.set_defaults(func=_cmd_card)
