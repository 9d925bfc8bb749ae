"""The settings of a training run (:class:`TrainConfig`), saved inside every checkpoint.

Torch-free on purpose: the command line builds ``orbitnet train``'s options and defaults from
these fields without importing torch.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, Dict, Optional, Tuple

import numpy as np

from ..constants import ANTIALIAS_MODES, PAPER_ELEVATIONS
from ..io import as_elevations
from .anchor_schedule import AnchorSchedule

__all__ = ["TrainConfig", "METRIC_COLUMNS", "VALIDATION_COLUMNS", "RESUME_OVERRIDABLE", "SHIPPED_MODEL"]

#: Metric columns of ``metrics.csv``, in order.
METRIC_COLUMNS = (
    "step",
    "stage",
    "lr",
    "total",
    "recon",
    "radius",
    "pair",
    "anchor",
    "anchor_weight",
    "real_total",
    "real_radius",
    "real_pair",
    "samples_per_s",
    "data_wait",
    "elapsed_s",
)
#: Columns of ``validation.csv`` (relative pose on the validation meshes, Fourier estimate).
VALIDATION_COLUMNS = ("step", "pairs", "accuracy_36", "within_5", "within_30", "median_error", "opposite")
#: Fields of a :class:`TrainConfig` that ``--resume`` may change; the others are the run's.
RESUME_OVERRIDABLE = frozenset(
    {
        "steps",
        "stage",
        "stage2_start",
        "real",
        "meshes",
        "dataset",
        "backgrounds",
        "workers",
        "shape_jitter",
        "color_shuffle",
        "mesh_memory",
        "deform",
        "mirror",
        "deform_variants",
        "cross_pairs",
        "anchor_schedule",
        "lr",
        "val_meshes",
        "val_every",
        "val_views",
        "log_every",
        "sample_every",
        "checkpoint_every",
        "keep_checkpoints",
        "device",
        "progress",
        "tensorboard",
        "plots",
        "memory_format",
        "compile",
    }
)


#: Memory layouts of the network (``TrainConfig.memory_format``), torch's names.
MEMORY_FORMATS = ("channels_last", "contiguous")

#: What ``orbitnet train --init`` without a path stands for: the model shipped with the package
#: (``orbitnet.checkpoints.DEFAULT_MODEL``, which the command line puts in its place).
SHIPPED_MODEL = "<shipped model>"

#: What runs written before these fields existed did, for their resume: no triangle budget and no
#: split check (their defaults would otherwise change an old run's data).
BEFORE_THE_FIELD = {
    "max_triangles": 0,
    "mesh_memory": 0,
    "split": "none",
    "antialias": "ssaa2",
    "memory_format": "contiguous",
    "procedural_version": 1,
    "augment": "",
    "compile": "none",
}


# --------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------


def _option(
    default: Any,
    group: str,
    help: str,
    *,
    metavar: Optional[str] = None,
    min: Optional[int] = None,
    choices: Optional[Tuple[Any, ...]] = None,
    default_text: Optional[str] = None,
    flag: Optional[str] = None,
    exclusive: Optional[str] = None,
    const: Optional[str] = None,
) -> Any:
    """A :class:`TrainConfig` field that ``orbitnet train`` exposes as ``--<name>`` (``_`` as ``-``).

    The field's ``metadata`` holds what the command line needs, torch-free:

    * ``group``: the section of ``orbitnet train --help`` ("data", "training", "validation",
      "run folder"); ``help``: its help text, in which ``{default}`` stands for the default (else
      ``(default: ...)`` is appended); ``metavar``.
    * ``min``: an integer field's least value (checked by :meth:`TrainConfig.validate` and by the
      option's parser alike); ``choices``: the values allowed.
    * ``default_text``: how the default reads where the value itself would not say it (``None``).
    * ``flag``: a boolean field set to False by this flag (``--no-plots``), which takes no value.
    * ``exclusive``: the name of a group of options that exclude each other (``--dataset`` and
      ``--live-render``).
    * ``const``: the option may be given without a value, and then takes this one (``--init``
      alone: :data:`SHIPPED_MODEL`).

    A mutable default (none today) would need ``default_factory``.
    """
    meta = {
        "group": group,
        "help": help,
        "metavar": metavar,
        "min": min,
        "choices": choices,
        "default_text": default_text,
        "flag": flag,
        "exclusive": exclusive,
        "const": const,
    }
    return field(default=default, metadata={k: v for k, v in meta.items() if v is not None})


@dataclass
class TrainConfig:
    """Settings of a training run; saved inside every checkpoint beside the model's config.

    Parameters
    ----------
    steps : int
        Iterations to train for, counted from the start of the run (a resumed run continues to
        the same total).
    batch_size : int
        Pairs per step and process.
    preset : {"auto", "paper", "cpu"}
        Network preset (:meth:`orbitnet.model.OrbitNetConfig.preset`); ``"auto"`` is
        ``"paper"`` on CUDA and ``"cpu"`` otherwise. Ignored when the trainer is given a model
        configuration.
    lr, lr_decay, lr_decay_every : float, float, int
        RMSProp learning rate, multiplied by ``lr_decay`` every ``lr_decay_every`` iterations.
        ``lr`` may change on ``--resume``: the schedule then continues from the new rate (times
        the decay reached so far), e.g. for a last phase at a lower rate.
    rmsprop_alpha, rmsprop_eps : float
        RMSProp's smoothing constant and epsilon (torch's defaults).
    stage : {1, 2}
        Training stage at step 0 (loss weights (100, 1, 3) or (100, 1, 5)).
    stage2_start : int or None
        Step at which a run that starts in stage 1 switches to stage 2; ``None``: never.
    meshes : str or None
        Folder of meshes for live rendering (``None``: the built-in procedural cars).
    dataset : str or None
        A ``render_orbits`` output folder: train on that static dataset instead of rendering.
    backgrounds : str or None
        Folder of photographs composited behind the inputs (``None``: the data source's default).
    real : str or None
        Real labelled images for stage 2's latent constraints.
    elevations : tuple of float
        Camera elevations of live-rendered pairs, degrees (the paper's -10, 0, ..., 50).
    workers : int
        DataLoader worker processes per rank (0: render in the training process).
    seed : int
        Seeds the model's initialisation, every RNG and the data streams (per rank).
    log_every, sample_every, checkpoint_every : int
        Period in steps of a ``metrics.csv`` row, of the plots, and of a checkpoint (0: only at
        the end of the run).
    keep_checkpoints : int
        Periodic ``step_XXXXXXX.pt`` files kept besides ``last.pt`` (the newest ones).
    out : str
        Run folder (checkpoints, logs, plots).
    device : str
        ``"auto"`` (CUDA when present), ``"cpu"``, ``"cuda"`` or ``"cuda:N"``.
    progress : bool
        Show a progress bar (rank 0 only).
    tensorboard : bool
        Also write TensorBoard event files when ``torch.utils.tensorboard`` imports.
    plots : bool
        Write the PNG plots (every ``sample_every`` steps and at the end).
    pair_loss : {"circle", "paper"}
        ``L_pair`` on the pose units projected onto the orbit circle (default), or on the raw
        units as the paper writes it, with which the pose collapses to the origin on this
        budget (see :class:`orbitnet.losses.PairLoss`).
    anchor_weight : float
        Weight ``beta4`` of the anchor term on the rendered inputs' known azimuths
        (:class:`orbitnet.losses.AnchorLoss`, not in the paper); 0 turns it off.
    anchor_schedule : str
        How that weight changes over the run (:class:`orbitnet.train.anchor_schedule.AnchorSchedule`):
        ``"constant"``, ``"linear:START:END"`` / ``"cosine:START:END"`` (the weight until step START,
        0 from END on) or ``"until:STEP"`` (0 from STEP on); :meth:`anchor_weight_at`.
        ``metrics.csv`` logs the weight in force (``anchor_weight``). May change on ``--resume``.
    antialias : {"ssaa2", "ssaa4", "msaa4", "none"}
        The renderer's anti-aliasing of live-rendered views (``orbitnet.render.Renderer``'s
        ``antialias``); ``ssaa2``, its default, is the measured best on llvmpipe (BENCHMARKS.md).
    max_triangles : int
        Triangle budget of each mesh file loaded for live rendering: heavier meshes are
        simplified at import (``Renderer.load(max_triangles=...)``); 0 turns it off. The default,
        8000, leaves every built-in and TORCS car as it is and speeds up heavy meshes 2.4-5.3x
        (BENCHMARKS.md, *Triangle budgets*).
    mesh_memory : int
        Byte budget, in MiB, of the meshes each rendering process keeps loaded
        (:class:`orbitnet.mesh_pool.MeshPool`): beyond it the least recently used are unloaded
        and reloaded (from the import cache) when drawn again, with the same pixels, so a data
        set larger than memory trains in bounded memory. It must hold one batch's meshes at
        once. 0: no byte limit. The default, 1024, holds every built-in and TORCS car many
        times over (docs/training.md, *Data sets larger than memory*). May change on ``--resume``.
    split : str
        The split file (``orbitnet.splits``, e.g. ``"cars-v1"``) whose val and test families
        training refuses in ``meshes`` (and whose train and test families it refuses in
        ``val_meshes``); ``"none"`` turns the check off. Meshes of no family pass.
    procedural : int or None
        Built-in procedural cars in the live mesh set: ``None`` gives 256 without ``meshes`` and
        none with them; with both, a pair is drawn from the mesh files with probability
        ``mesh_share`` and from the procedural cars otherwise.
    mesh_share : float
        See ``procedural``.
    shape_jitter : float
        Live rendering's shape augmentation in [0, 1): per-pair scale factors along each
        object's length, width and height drawn from [1 - shape_jitter, 1] and divided by
        the largest (see
        :class:`orbitnet.data.LiveOrbitData`); 0 turns it off. May change on ``--resume``.
    color_shuffle : float
        Live rendering's colour augmentation in [0, 1]: the probability that a pair's object has
        its RGB channels reordered (:func:`orbitnet.data.shuffle_channels`); 0 turns it off.
        May change on ``--resume``.
    deform, mirror, deform_variants : float, float, int
        Geometric augmentation of the ``meshes`` cars (:class:`orbitnet.geometry_aug.GeometryAug`,
        :class:`orbitnet.data.LiveOrbitData`); 0: off. May change on ``--resume``.
    cross_pairs : float
        Probability in [0, 1] that a pair's second input is another car, at its own known azimuth
        (not in the paper; :class:`orbitnet.data.LiveOrbitData`). 0: off. May change on ``--resume``.
    val_meshes : str or None
        Folder of held-out meshes for validation during training: every ``val_every`` steps
        and at the end, relative pose over pairs of ``val_views`` test views per mesh and
        elevation (the protocol of :func:`orbitnet.evaluate.evaluate_meshes`, the same views
        each time) is measured and written to ``validation.csv``, TensorBoard and
        ``plots/validation.png``. The views are rendered once, in a separate process.
    val_every, val_views : int
        See ``val_meshes``.
    init : str or None
        A model file (``orbitnet export``'s, the shipped ``orbitnet.checkpoints.DEFAULT_MODEL``,
        or a training checkpoint) whose weights a new run starts from, with a fresh optimiser and
        schedule at step 0 (fine-tuning). The run takes the file's model configuration; a
        ``preset`` other than ``"auto"`` (or a model configuration given to the trainer) must
        match it. The file's path, SHA-256, step and note are recorded in the run's checkpoints
        (``init``) and in ``RUN_DIR/init.json``. Read when the run starts only: a resumed run does
        not need the file. ``None``: a network initialised from ``seed``.
    memory_format : {"contiguous", "channels_last"}
        Memory layout of the network's weights and of its input images (and so of its
        activations): ``channels_last`` (NHWC) is the measured faster one on the CPU
        (BENCHMARKS.md, *Training step cost*); its losses differ from ``contiguous``'s in the
        last float32 digits, so the default stays ``contiguous``, with which every earlier run
        resumes exactly. May change on ``--resume``.
    compile : {"none", "inductor", ...}
        ``torch.compile`` the network with this backend (``"inductor"``): about as fast as
        ``channels_last`` once compiled, and the first step pays the compilation (26 s on 2
        cores with an empty inductor cache, BENCHMARKS.md); a compilation that fails falls back
        to eager with a warning. ``none``: eager. May change on ``--resume``.
    """

    # Each field that ``orbitnet train`` exposes carries its option's help text and group in its
    # metadata (see :func:`_option`); the command line builds its options and defaults from them.
    steps: int = _option(15000, "training", "total training steps of the run", metavar="N", min=1)
    batch_size: int = _option(16, "training", "pairs per step and process", metavar="B", min=1)
    preset: str = _option(
        "auto",
        "training",
        "network: 'paper' (decodes all 36 views), 'cpu' (narrower, 8 random "
        "views a step); auto = paper on CUDA, cpu otherwise",
        choices=("auto", "paper", "cpu"),
    )
    lr: float = _option(
        1e-4,
        "training",
        "initial learning rate (default: {default}); with --resume, the schedule continues from this rate",
        metavar="LR",
    )
    lr_decay: float = 0.95
    lr_decay_every: int = 10000
    rmsprop_alpha: float = 0.99
    rmsprop_eps: float = 1e-8
    stage: int = _option(
        1, "training", "training stage at step 0 (default: {default}, or 2 with --real)", choices=(1, 2)
    )
    stage2_start: Optional[int] = _option(
        None, "training", "switch from stage 1 to stage 2 at this step", metavar="STEP", min=0, default_text="never"
    )
    meshes: Optional[str] = _option(
        None,
        "data",
        "folder of car meshes to render, any format assimp reads; ShapeNetCore layouts are recognised",
        metavar="DIR",
        default_text="built-in procedural cars",
    )
    dataset: Optional[str] = _option(
        None,
        "data",
        "train on a static render_orbits output folder instead",
        metavar="DIR",
        exclusive="source",
        default_text="live rendering, as with --live-render",
    )
    backgrounds: Optional[str] = _option(
        None,
        "data",
        "photographs composited behind the inputs",
        metavar="DIR",
        default_text="the photos bundled with scikit-image",
    )
    real: Optional[str] = _option(
        None,
        "data",
        "real labelled images for stage 2's latent constraints; alone it "
        "trains in stage 2 from the start, with --resume from the checkpoint",
        metavar="DIR",
        default_text="none",
    )
    elevations: Tuple[float, ...] = _option(
        PAPER_ELEVATIONS,
        "data",
        "camera elevations of live-rendered pairs, START:STOP[:STEP] or a comma list",
        metavar="LIST",
    )
    workers: int = _option(2, "data", "DataLoader worker processes per rank", metavar="W", min=0)
    seed: int = _option(0, "training", "random seed", metavar="S", min=0)
    log_every: int = _option(
        50,
        "run folder",
        "steps per metrics.csv / TensorBoard row (their mean), 0 = one row at the end",
        metavar="N",
        min=0,
    )
    sample_every: int = _option(
        1000, "run folder", "steps between plot refreshes, 0 = only at the end", metavar="N", min=0
    )
    checkpoint_every: int = _option(
        1000, "run folder", "steps between checkpoints, 0 = only at the end", metavar="N", min=0
    )
    keep_checkpoints: int = _option(
        3, "run folder", "periodic step_XXXXXXX.pt files kept besides last.pt", metavar="N", min=0
    )
    out: str = _option("runs/orbitnet", "run folder", "folder for checkpoints, logs and plots", metavar="RUN_DIR")
    device: str = _option(
        "auto", "training", "auto, cpu, cuda or cuda:N (default: {default} = CUDA when present)", metavar="DEV"
    )
    progress: bool = _option(True, "run folder", "no progress bar", flag="--no-progress")
    tensorboard: bool = _option(
        True, "run folder", "CSV logs only, no TensorBoard event files", flag="--no-tensorboard"
    )
    plots: bool = _option(True, "run folder", "no PNG plots", flag="--no-plots")
    pair_loss: str = _option(
        "circle",
        "training",
        "L_pair on the pose units projected onto the orbit circle "
        "(circle), or on the raw units as in the paper (paper), which lets the pose "
        "collapse to 0",
        choices=("circle", "paper"),
    )
    anchor_weight: float = _option(
        0.0,
        "training",
        "weight of the anchor term, not in the paper: the pose unit "
        "of a rendered input pulled to its known azimuth on the orbit circle; it fixes "
        "the orbit's phase and speeds pose learning (default: {default}, off)",
        metavar="W",
    )
    anchor_schedule: str = _option(
        "constant",
        "training",
        "how the anchor weight goes to 0 once the phase is fixed: until:STEP (dropped at STEP), "
        "linear:START:END or cosine:START:END (full weight until START, 0 from END on), or constant",
        metavar="SPEC",
    )
    antialias: str = _option(
        "ssaa2",
        "data",
        "anti-aliasing of live-rendered views: 2x or 4x supersampling, 4x multisampling, or none",
        choices=ANTIALIAS_MODES,
    )
    max_triangles: int = _option(
        8000,
        "data",
        "triangle budget of each mesh file: heavier meshes are simplified at import, 0 turns it off",
        metavar="N",
        min=0,
    )
    mesh_memory: int = _option(
        1024,
        "data",
        "MiB of loaded meshes each rendering process keeps: beyond it the least recently used are "
        "unloaded and reloaded when drawn again (same pixels); 0: no limit",
        metavar="MB",
        min=0,
    )
    split: str = _option(
        "cars-v1",
        "data",
        "split file of body families: training refuses --meshes of its val and test families, "
        "validation its train and test families ('none': no check)",
        metavar="NAME",
    )
    procedural_version: int = _option(
        1,
        "data",
        "procedural car family: 1 (boxy saloons, what runs before version 2 used) or 2 (ten body "
        "types, random lamps and liveries: docs/procedural_cars.md)",
        choices=(1, 2),
    )
    augment: str = _option(
        "",
        "data",
        "appearance and camera randomisation of live pairs, NAME=STRENGTH[,...] with NAME one of "
        "greyscale, hue, contrast, brightness (inputs and targets alike), camera, box_jitter, "
        "truncation, occlusion, blur, noise, jpeg (inputs only); see orbitnet.augment.Augment",
        metavar="SPEC",
        default_text="none",
    )
    procedural: Optional[int] = _option(
        None,
        "data",
        "built-in procedural cars in the mesh set (default: {default}); "
        "with --meshes, pairs come from the files with probability --mesh-share "
        "and from the procedural cars otherwise",
        metavar="N",
        min=0,
        default_text="256 without --meshes, none with it",
    )
    mesh_share: float = _option(
        0.5, "data", "share of pairs drawn from --meshes when --procedural is also given", metavar="P"
    )
    shape_jitter: float = _option(
        0.0,
        "data",
        "shape augmentation: scale each pair's object along its length, "
        "width and height by factors from [1-J, 1], divided by the largest, so its "
        "proportions change (default: {default}, off; may change on --resume)",
        metavar="J",
    )
    color_shuffle: float = _option(
        0.0,
        "data",
        "colour augmentation: the probability that a pair's object has "
        "its RGB channels put in another order, keeping its livery's pattern and "
        "shading (default: {default}, off; may change on --resume)",
        metavar="P",
    )
    deform: float = _option(
        0.0,
        "data",
        "geometric augmentation of the --meshes cars: --deform-variants shapes per car, the first "
        "as it is, the others with overhangs, wheelbase, roof height and taper stretched by up to "
        "D/2 (default: {default}, off)",
        metavar="D",
    )
    mirror: float = _option(
        0.0,
        "data",
        "probability that a pair's --meshes car is its mirror image, left and right swapped (default: {default}, off)",
        metavar="P",
    )
    deform_variants: int = _option(4, "data", "shapes per --meshes car with --deform", metavar="N", min=1)
    cross_pairs: float = _option(
        0.0,
        "data",
        "probability that a pair's second input is another car at its own known azimuth, so that the "
        "pair loss and unit swap ask the pose code to mean the same for every car (default: {default}, off)",
        metavar="P",
    )
    val_meshes: Optional[str] = _option(
        None,
        "validation",
        "held-out meshes: measure relative pose on them every "
        "--val-every steps and at the end (validation.csv, TensorBoard, "
        "plots/validation.png)",
        metavar="DIR",
        default_text="none",
    )
    val_every: int = _option(1000, "validation", "steps between validations", metavar="N", min=1)
    val_views: int = _option(12, "validation", "validation views per mesh and elevation", metavar="V", min=2)
    memory_format: str = _option(
        "channels_last",
        "training",
        "memory layout of the network and its inputs: channels_last (NHWC, 8-9%% a step faster on "
        "a CPU, BENCHMARKS.md) or contiguous (NCHW; losses equal to float32 rounding)",
        choices=MEMORY_FORMATS,
    )
    compile: str = _option(
        "none",
        "training",
        "torch.compile the network with this backend (--compile alone: inductor); a failed "
        "compilation falls back to eager with a warning",
        metavar="BACKEND",
        const="inductor",
    )
    init: Optional[str] = _option(
        None,
        "training",
        "fine-tune: start from the weights of this model file (orbitnet export's, or a checkpoint), "
        "with a fresh optimiser and schedule at step 0 and the file's network; without a path, the "
        "model shipped with orbitnet",
        metavar="MODEL.pt",
        const=SHIPPED_MODEL,
        default_text="a new network from --seed",
    )

    def __post_init__(self) -> None:
        self.elevations = as_elevations(self.elevations)
        for name in ("meshes", "dataset", "backgrounds", "real", "out", "val_meshes", "init"):
            value = getattr(self, name)
            if isinstance(value, os.PathLike):
                setattr(self, name, os.fspath(value))
        self.validate()

    def _check_choices(self) -> None:
        if self.memory_format not in MEMORY_FORMATS:
            raise ValueError(f"memory_format must be one of {', '.join(MEMORY_FORMATS)}, got {self.memory_format!r}")
        if not isinstance(self.compile, str) or not self.compile:
            raise ValueError(f"compile must be 'none' or a torch.compile backend name, got {self.compile!r}")
        if self.antialias not in ANTIALIAS_MODES:
            raise ValueError(f"antialias must be one of {', '.join(ANTIALIAS_MODES)}, got {self.antialias!r}")
        if self.procedural_version not in (1, 2) or isinstance(self.procedural_version, bool):
            raise ValueError(f"procedural_version must be 1 or 2, got {self.procedural_version!r}")
        if not isinstance(self.augment, str):
            raise ValueError(f"augment must be a string NAME=STRENGTH[,...], got {self.augment!r}")
        if self.augment and self.dataset is not None:
            raise ValueError("augment applies to live rendering, but a static dataset was given")
        from ..augment import Augment  # torch, only once a config is built
        from ..geometry_aug import GeometryAug
        from ..splits import available_splits

        Augment.make(self.augment_options())  # names and ranges checked where they are defined
        if AnchorSchedule.parse(self.anchor_schedule).shape != "constant" and not self.anchor_weight:
            raise ValueError(f"anchor_schedule {self.anchor_schedule!r} has nothing to anneal: anchor_weight is 0")
        if GeometryAug(self.deform, self.mirror, self.deform_variants).active and self.dataset is not None:
            raise ValueError("deform and mirror apply to live rendering, but a static dataset was given")
        if isinstance(self.cross_pairs, bool) or not isinstance(self.cross_pairs, (int, float)):
            raise ValueError(f"cross_pairs must be a number within [0, 1], got {self.cross_pairs!r}")
        if not 0.0 <= self.cross_pairs <= 1.0 or (self.cross_pairs and self.dataset is not None):
            raise ValueError(f"cross_pairs must be within [0, 1] and needs live rendering, got {self.cross_pairs!r}")

        if self.split != "none" and self.split not in available_splits():
            raise ValueError(
                f"split must be 'none' or one of the split files {', '.join(available_splits())}, got {self.split!r}"
            )

    def _check_paths(self) -> None:
        for name in ("meshes", "dataset", "backgrounds", "real", "val_meshes"):
            v = getattr(self, name)
            if v is not None and not Path(v).is_dir():
                raise ValueError(f"{name} must be an existing folder, got {v!r}")
        if not isinstance(self.out, str) or not self.out:
            raise ValueError(f"out must be a folder path, got {self.out!r}")
        if self.init is not None and (not isinstance(self.init, str) or not self.init):
            raise ValueError(f"init must be the path of a model file, got {self.init!r}")

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first field that breaks its contract."""

        def integer(name: str, low: int) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {v!r}")

        least = {f.name: f.metadata["min"] for f in fields(self) if "min" in f.metadata}
        integer("lr_decay_every", 1)
        for name, low in least.items():  # steps, batch_size, workers, seed, the periods, val_*
            if name not in ("stage2_start", "procedural"):  # None allowed: checked below
                integer(name, low)
        if (
            isinstance(self.anchor_weight, bool)
            or not isinstance(self.anchor_weight, (int, float))
            or not 0.0 <= self.anchor_weight < math.inf
        ):
            raise ValueError(f"anchor_weight must be a non-negative number, got {self.anchor_weight!r}")
        if self.procedural is not None:
            integer("procedural", least["procedural"])
            if self.procedural == 0 and self.meshes is None and self.dataset is None:
                raise ValueError("procedural is 0 and no meshes were given: nothing to render")
        if not isinstance(self.mesh_share, (int, float)) or not 0.0 < self.mesh_share < 1.0:
            raise ValueError(f"mesh_share must be within (0, 1), got {self.mesh_share!r}")
        if (
            isinstance(self.shape_jitter, bool)
            or not isinstance(self.shape_jitter, (int, float))
            or not 0.0 <= self.shape_jitter < 1.0
        ):
            raise ValueError(f"shape_jitter must be within [0, 1), got {self.shape_jitter!r}")
        if (
            isinstance(self.color_shuffle, bool)
            or not isinstance(self.color_shuffle, (int, float))
            or not 0.0 <= self.color_shuffle <= 1.0
        ):
            raise ValueError(f"color_shuffle must be within [0, 1], got {self.color_shuffle!r}")
        self._check_choices()
        if self.pair_loss not in ("circle", "paper"):
            raise ValueError(f"pair_loss must be 'circle' or 'paper', got {self.pair_loss!r}")
        if self.preset not in ("auto", "paper", "cpu"):
            raise ValueError(f"preset must be 'auto', 'paper' or 'cpu', got {self.preset!r}")
        for name, low_open in (("lr", 0.0), ("rmsprop_eps", 0.0)):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not v > low_open or not math.isfinite(v):
                raise ValueError(f"{name} must be a positive number, got {v!r}")
        for name in ("lr_decay", "rmsprop_alpha"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not 0.0 < v <= 1.0:
                raise ValueError(f"{name} must be within (0, 1], got {v!r}")
        if self.stage not in (1, 2) or isinstance(self.stage, bool):
            raise ValueError(f"stage must be 1 or 2, got {self.stage!r}")
        if self.stage2_start is not None:
            integer("stage2_start", least["stage2_start"])
            if self.stage == 2:
                raise ValueError("stage2_start applies to a run that starts in stage 1, but stage is 2")
        if self.real is not None and self.stage == 1 and self.stage2_start is None:
            raise ValueError(
                "real images feed stage 2 only: also give stage 2 (--stage 2) or "
                "the step to switch at (--stage2-start STEP)"
            )
        if self.dataset is not None and self.shape_jitter > 0:
            raise ValueError("shape_jitter applies to live rendering, but a static dataset was given")
        if self.dataset is not None and self.color_shuffle > 0:
            raise ValueError("color_shuffle applies to live rendering, but a static dataset was given")
        if self.dataset is not None and self.meshes is not None:
            raise ValueError(
                "meshes applies to live rendering, but a static dataset was given "
                "(--meshes and --dataset exclude each other)"
            )
        self._check_paths()
        from ..checkpoints import resolve_device  # torch, only once a config is built

        resolve_device(self.device)  # raises for bad or unavailable devices

    def stage_at(self, step: int) -> int:
        """The training stage in force at ``step`` (0-based iteration index)."""
        if self.stage2_start is not None and step >= self.stage2_start:
            return 2
        return self.stage

    def anchor_weight_at(self, step: int) -> float:
        """The anchor term's weight at ``step`` (0-based iteration index): ``anchor_weight`` times
        the factor of ``anchor_schedule``."""
        return self.anchor_weight * AnchorSchedule.parse(self.anchor_schedule).factor(step)

    def augment_options(self) -> Dict[str, float]:
        """``augment`` as ``{name: strength}`` (``"blur=0.5,jpeg=0.3"``); ``ValueError`` naming a bad item."""
        out: Dict[str, float] = {}
        for item in filter(None, (part.strip() for part in self.augment.split(","))):
            name, eq, value = item.partition("=")
            try:
                out[name.strip()] = float(value)
            except ValueError:
                raise ValueError(f"augment: {item!r} is not NAME=STRENGTH (e.g. 'blur=0.5,jpeg=0.3')") from None
            if not eq:
                raise ValueError(f"augment: {item!r} is not NAME=STRENGTH (e.g. 'blur=0.5,jpeg=0.3')")
        return out

    def to_dict(self) -> Dict[str, Any]:
        """Plain-Python dict (lists for tuples), for checkpoints and JSON."""
        d = asdict(self)
        d["elevations"] = list(self.elevations)
        return d

    @classmethod
    def from_dict(cls, d: Dict[str, Any], **overrides: Any) -> "TrainConfig":
        """Inverse of :meth:`to_dict`, with fields replaced by ``overrides``.

        Unknown keys raise ``ValueError``; keys missing from ``d`` take their defaults.
        """
        known = {f.name for f in fields(cls)}
        unknown = sorted((set(d) | set(overrides)) - known)
        if unknown:
            raise ValueError(f"unknown TrainConfig fields {unknown}; known fields are {sorted(known)}")
        # A checkpoint written before a field existed ran with what the field now names.
        before = {k: v for k, v in BEFORE_THE_FIELD.items() if k not in d}
        return cls(**{**before, **d, **overrides})
