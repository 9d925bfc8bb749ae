"""The training loop: :class:`Trainer` sets a run up (or resumes it), runs the steps, and calls
its hooks before and after each step (detectron2's ``TrainerBase.train``).

The step itself (paper section 3.3): a batch of pairs through both branches of
:class:`orbitnet.model.OrbitNet`, ``beta1 * L_recon + beta2 * L_radius + beta3 * L_pair``
(:class:`orbitnet.losses.OrbitLoss`, plus stage 2's latent constraints on real pairs), one
RMSProp update and one step of the learning-rate schedule. Everything periodic (metrics rows
and their writers, validation, checkpoints, plots, the progress bar, stop signals) is a hook:
see :meth:`Trainer.build_hooks`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import random
import sys
import time
import warnings
import weakref
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple, Union

import numpy as np
import torch
from torch import Tensor, nn

from .._version import __version__
from ..batch import OrbitBatch
from ..checkpoints import CHECKPOINT_FORMAT, DEFAULT_MODEL, checkpoint_path, load_checkpoint, resolve_device
from ..io import atomic_write, find_meshes
from ..losses import OrbitLoss
from ..model import OrbitNet, OrbitNetConfig, OrbitNetOutput
from .config import METRIC_COLUMNS, RESUME_OVERRIDABLE, SHIPPED_MODEL, VALIDATION_COLUMNS, TrainConfig
from .dist import all_gather, any_rank, init_distributed
from .hooks import CheckpointHook, HookBase, PlotHook, ProgressHook, StopSignalsHook
from .metrics import CSVHook, Meter, MetricsHook, TensorBoardHook
from .sources import (
    batch_iterator,
    check_protocol,
    check_source,
    close_batches,
    make_data,
    make_real_data,
    worker_message,
)
from .state import (
    DivergedError,
    TrainingError,
    TrainResult,
    check_init_config,
    read_init,
    rng_state,
    set_rng_state,
    write_checkpoint,
)
from .validation import ValidationHook

__all__ = ["Trainer"]


class _Objective(nn.Module):
    """The loss of one step: the model on the rendered pairs, and on real pairs in stage 2
    (one module, so that DistributedDataParallel sees one forward for both passes)."""

    def __init__(self, model: OrbitNet, pair_loss: str = "circle", anchor_weight: float = 0.0, compile: str = "none"):
        super().__init__()
        self.model = model
        # torch.compile'd model (same parameters), or None: eager. Compiling happens at the first
        # call; a failure then (or an unknown backend now) falls back to eager for the whole run.
        self.compiled = None
        if compile != "none":
            try:
                self.compiled = torch.compile(model, backend=compile)
            except Exception as e:  # an unknown backend, a platform torch.compile does not support
                _compile_failed(e)
        cfg = model.config
        self.losses = nn.ModuleList(
            [
                OrbitLoss.for_stage(
                    s, K=cfg.K, radius=cfg.radius, pair_on_circle=pair_loss == "circle", anchor_weight=anchor_weight
                )
                for s in (1, 2)
            ]
        )

    def forward(
        self, batch: OrbitBatch, real: Optional[OrbitBatch], stage: int, anchor_weight: Optional[float] = None
    ) -> Tuple[Tensor, Dict[str, float], OrbitNetOutput]:
        loss = self.losses[stage - 1]
        out = self._model(batch.x1, batch.x2, batch.pose_diff, batch.steps)
        # The anchor needs azimuths in the canonical frame: rendered pairs have them. Its weight
        # this step is the schedule's (TrainConfig.anchor_weight_at).
        total, terms = loss(
            out,
            batch.target1,
            batch.target2,
            batch.has_target,
            theta1=batch.theta1,
            theta2=batch.theta2,
            anchor_weight=anchor_weight,
        )
        if real is not None:
            # Real images: latent constraints only (no target orbit to reconstruct).
            real_out = self._model(real.x1, real.x2, real.pose_diff, decode=False)
            real_total, real_terms = loss(real_out)
            total = total + real_total
            terms = {
                **terms,
                "total": float(total.detach()),
                "real_total": real_terms["total"],
                "real_radius": real_terms["radius"],
                "real_pair": real_terms["pair"],
            }
        return total, terms, out

    def _model(self, *args: Any, **kwargs: Any) -> OrbitNetOutput:
        if self.compiled is not None:
            try:
                return self.compiled(*args, **kwargs)
            except Exception as e:  # the compiler's errors have no common type (C++ toolchain, dynamo, inductor)
                self.compiled = None
                _compile_failed(e)
        return self.model(*args, **kwargs)


def _compile_failed(e: Exception) -> None:
    lines = str(e).strip().splitlines() or [""]
    warnings.warn(
        f"torch.compile of the network failed ({type(e).__name__}: {lines[0]}): training goes on "
        "without it (as with --compile none)",
        RuntimeWarning,
        stacklevel=3,
    )


class Trainer:
    """Trains an :class:`OrbitNet` on a stream of :class:`OrbitBatch` pairs.

    Parameters
    ----------
    config : TrainConfig
    model_config : OrbitNetConfig, optional
        The network; default ``OrbitNetConfig.preset(config.preset)`` (``"auto"``: ``"paper"``
        on CUDA, ``"cpu"`` otherwise).
    data : iterable of OrbitBatch, optional
        The rendered (or static) pairs. A torch ``IterableDataset`` is read through a
        ``DataLoader(batch_size=None, num_workers=config.workers)`` (started with the source's
        ``multiprocessing_context`` attribute if it has one, else the platform default;
        workers ignore SIGINT, which the trainer handles); any other iterable directly.
        Default: :func:`make_data`. On resume, a source with ``load_state_dict()`` gets the
        state its ``state_dict()`` gave at the checkpoint, and then a source with
        ``skip_to(n)`` is told the number of batches already trained on (exact whatever the
        workers had prefetched, for sources whose batch ``n`` depends only on ``n``).
    real_data : iterable of OrbitBatch, optional
        Stage 2's real pairs (``has_target`` False), read only while stage 2 is in force.
        Default: :func:`make_real_data` when ``config.real`` is set.
    hooks : sequence of HookBase, optional
        Periodic actions of the caller's, called after the run's own (:meth:`build_hooks`).
    init : str or PathLike, optional
        Fine-tune: start from the weights of this model file (sets ``config.init``, see
        :class:`TrainConfig`); the optimiser and schedule are fresh and the run starts at step 0.
        Without ``model_config``, and with ``config.preset`` ``"auto"``, the run takes the file's
        network; otherwise they must match it (``ValueError`` naming the fields that differ).
        The provenance of the file is :attr:`init_source`.
    resume : dict, optional
        A training checkpoint's state (:func:`orbitnet.checkpoints.load_checkpoint`) to continue
        from instead of starting (what :meth:`from_checkpoint` passes; ``config.init`` is not
        read again).

    Notes
    -----
    Every periodic action is a hook (:class:`HookBase`; the run's own from :meth:`build_hooks`,
    all of them in :attr:`hooks`, in calling order). Hooks read what the loop shares: ``step``,
    ``meter`` (the loss terms since the last metrics row), ``last_batch`` / ``last_output``,
    ``history`` / ``val_history``, and at the end ``stopped_by``, ``interrupted`` and
    ``checkpoint``; :meth:`request_stop` ends the run before the next step.

    Under ``torchrun`` the trainer joins the process group (:func:`init_distributed`), wraps
    the model in ``DistributedDataParallel``, and only rank 0 writes checkpoints, logs and
    plots. Every rank must be given (or build) its own data stream for its rank.

    For a reproducible run, construction seeds the process-wide RNGs of ``torch``, ``numpy``
    and ``random`` from ``config.seed`` (and the rank), and :meth:`fit` restores them from the
    checkpoint on resume: code that shares the process and relies on those RNGs sees them
    reseeded.
    """

    def __init__(
        self,
        config: TrainConfig,
        model_config: Optional[OrbitNetConfig] = None,
        data: Optional[Iterable[OrbitBatch]] = None,
        real_data: Optional[Iterable[OrbitBatch]] = None,
        hooks: Optional[Sequence[HookBase]] = None,
        init: Optional[Union[str, os.PathLike]] = None,
        resume: Optional[Dict[str, Any]] = None,
    ):
        if not isinstance(config, TrainConfig):
            raise ValueError(f"config must be a TrainConfig, got {type(config).__name__}")
        if init is not None:
            config = dataclasses.replace(config, init=os.fspath(init))
        if config.init == SHIPPED_MODEL:
            config = dataclasses.replace(config, init=os.fspath(DEFAULT_MODEL))
        self.config = config
        self.dist = init_distributed(config.device)
        self.device = resolve_device(config.device, self.dist.local_rank)
        #: Provenance of the weights the run started from (``config.init``), or None.
        self.init_source: Optional[Dict[str, Any]] = None
        initial = None
        if config.init is not None and resume is None:
            initial, self.init_source = read_init(config.init)
            model_config = self._init_network(initial.config, model_config)
        if model_config is None:
            preset = config.preset
            if preset == "auto":
                preset = "paper" if self.device.type == "cuda" else "cpu"
            model_config = OrbitNetConfig.preset(preset)
        if not isinstance(model_config, OrbitNetConfig):
            raise ValueError(f"model_config must be an OrbitNetConfig, got {type(model_config).__name__}")
        self._build_model(model_config, initial)
        self.step = 0
        self.history: List[Dict[str, float]] = []  # one row per metrics row (METRIC_COLUMNS)
        self.val_history: List[Dict[str, float]] = []  # one row per validation (VALIDATION_COLUMNS)
        self.elapsed = 0.0  # training seconds over all sessions of the run
        # Batches taken from each source so far (a source with skip_to() resumes from them).
        self.batches_read = {"data": 0, "real_data": 0}
        self.run_dir = Path(config.out)
        self.data = data if data is not None else make_data(config, model_config, self.dist)
        self.real_data = real_data if real_data is not None else make_real_data(config, model_config, self.dist)
        for what, source in (("data", self.data), ("real_data", self.real_data)):
            check_source(what, source, config, model_config)
        self.resumed = False
        self._pending_rng: Optional[Dict[str, Any]] = None
        self._updating = False
        self._batches = self._real_batches = None
        self._new_session()
        self.hooks: List[HookBase] = []
        self.register_hooks(self.build_hooks())
        self.register_hooks(hooks or [])
        if resume is not None:
            self.load_state(resume)

    def _init_network(self, saved: OrbitNetConfig, model_config: Optional[OrbitNetConfig]) -> OrbitNetConfig:
        """The network of a run started from a model file: the file's, which a model configuration
        or a preset given for the run must match."""
        init = self.config.init
        if model_config is not None:
            if not isinstance(model_config, OrbitNetConfig):
                raise ValueError(f"model_config must be an OrbitNetConfig, got {type(model_config).__name__}")
            check_init_config(init, saved, model_config, "the model configuration given")
        elif self.config.preset != "auto":
            preset = self.config.preset
            check_init_config(init, saved, OrbitNetConfig.preset(preset), f"preset {preset!r}")
        return saved

    def _build_model(self, model_config: OrbitNetConfig, initial: Optional[OrbitNet] = None) -> None:
        """The model (with the weights of ``initial`` when given), its objective (DDP-wrapped
        under torchrun), a fresh optimiser and schedule."""
        config = self.config
        if self.device.type == "cuda":
            torch.backends.cudnn.benchmark = True
            torch.set_float32_matmul_precision("high")
        # The same initialisation on every rank (DDP also broadcasts rank 0's), then
        # per-rank streams for everything random after it.
        torch.manual_seed(config.seed)
        self.model = OrbitNet(model_config)
        if initial is not None:  # the same weights on every rank: all read the same file
            self.model.load_state_dict(initial.state_dict())
        layout = torch.channels_last if config.memory_format == "channels_last" else torch.contiguous_format
        self.model.to(self.device, memory_format=layout)
        rank_seed = config.seed + 1000003 * self.dist.rank
        torch.manual_seed(rank_seed)
        np.random.seed(rank_seed % 2**32)
        random.seed(rank_seed)
        objective = _Objective(self.model, config.pair_loss, config.anchor_weight, config.compile).to(self.device)
        if self.dist.enabled:
            from torch.nn.parallel import DistributedDataParallel

            ids = [self.device.index] if self.device.type == "cuda" else None
            objective = DistributedDataParallel(objective, device_ids=ids)
        self.objective = objective
        self.optimizer = torch.optim.RMSprop(
            self.model.parameters(), lr=config.lr, alpha=config.rmsprop_alpha, eps=config.rmsprop_eps
        )
        self.scheduler = torch.optim.lr_scheduler.StepLR(
            self.optimizer, step_size=config.lr_decay_every, gamma=config.lr_decay
        )

    def _new_session(self) -> None:
        """What :meth:`fit` and the hooks share during one session (one call of fit)."""
        self.meter = Meter()
        self.last_batch: Optional[OrbitBatch] = None
        self.last_output: Optional[OrbitNetOutput] = None
        self.stop_request: Optional[str] = None  # set by request_stop()
        self.stopped_by: Optional[str] = None
        self.interrupted = False  # cut short: by a KeyboardInterrupt or a failure to read data
        self.checkpoint: Optional[Path] = None  # written last in this session
        self.progress_bar = None  # set by the ProgressHook while it shows one

    # ---- hooks ----------------------------------------------------------------------------

    def build_hooks(self) -> List[HookBase]:
        """The run's own periodic actions, in the order :meth:`fit` calls them.

        Every rank: stop signals, metrics rows (a mean over the ranks) and checkpoints (every
        rank's RNG states). Rank 0 only: the progress bar (before the metrics rows, which reset
        the meter it shows), validation, ``metrics.csv`` / ``validation.csv`` and TensorBoard
        (after validation, whose rows they write too), then the plots, after the checkpoint.
        """
        cfg, main = self.config, self.dist.is_main
        hooks: List[HookBase] = [StopSignalsHook(quiet=not main)]
        if main and cfg.progress:
            hooks.append(ProgressHook())
        hooks.append(MetricsHook(cfg.log_every))
        if main:
            if cfg.val_meshes:
                check_protocol(cfg, val_meshes=_mesh_files(cfg.val_meshes))
                hooks.append(ValidationHook(cfg.val_meshes, cfg.val_every, cfg.val_views))
            hooks.append(CSVHook("metrics.csv", METRIC_COLUMNS, "history"))
            hooks.append(CSVHook("validation.csv", VALIDATION_COLUMNS, "val_history", keep_empty=bool(cfg.val_meshes)))
            if cfg.tensorboard:
                hooks.append(TensorBoardHook())
        hooks.append(CheckpointHook(cfg.checkpoint_every))
        if main and cfg.plots:
            hooks.append(PlotHook(cfg.sample_every))
        return hooks

    def register_hooks(self, hooks: Sequence[HookBase]) -> None:
        """Append ``hooks`` to :attr:`hooks`; each gets ``hook.trainer``, a weak proxy of this
        trainer (a hook does not keep its trainer alive)."""
        for hook in hooks:
            if not isinstance(hook, HookBase):
                raise ValueError(f"hooks must be HookBase instances, got {type(hook).__name__}")
            hook.trainer = weakref.proxy(self)
        self.hooks.extend(hooks)

    def _call_hooks(self, event: str) -> None:
        for hook in self.hooks:
            getattr(hook, event)()

    def _close_hooks(self) -> None:
        """Every hook's ``close``, even when one fails (the first error is raised after them all)."""
        error: Optional[BaseException] = None
        for hook in self.hooks:
            try:
                hook.close()
            except BaseException as e:  # re-raised below, once every hook is closed
                error = error or e
        if error is not None:
            raise error

    def request_stop(self, reason: str) -> None:
        """Ask the loop to stop before the next step (all ranks stop at the same step)."""
        self.stop_request = reason

    def say(self, text: str) -> None:
        """A line on stderr, above the progress bar while one is shown."""
        if self.progress_bar is not None:
            self.progress_bar.write(text)
        else:
            print(text, file=sys.stderr)

    # ---- construction from a checkpoint ---------------------------------------------------

    @classmethod
    def from_checkpoint(
        cls,
        run: Union[str, os.PathLike],
        data: Optional[Iterable[OrbitBatch]] = None,
        real_data: Optional[Iterable[OrbitBatch]] = None,
        hooks: Optional[Sequence[HookBase]] = None,
        **overrides: Any,
    ) -> "Trainer":
        """Continue a run: its configurations and state from ``run`` (folder or file).

        ``overrides`` may change the fields in :data:`RESUME_OVERRIDABLE` (e.g. ``steps``,
        ``workers``, ``real``); the others belong to the run and raise ``ValueError`` if they
        differ. ``out`` becomes the checkpoint's folder.
        """
        if overrides.get("init") is not None:
            raise ValueError(
                "init and resume exclude each other: a resumed run continues from its own checkpoint "
                "(start a new run to fine-tune from a model file)"
            )
        overrides.pop("init", None)
        path = checkpoint_path(run)
        state = load_checkpoint(path)
        saved = state["train_config"]
        fixed = {k: v for k, v in overrides.items() if k not in RESUME_OVERRIDABLE and k != "out"}
        for k, v in fixed.items():
            if k not in saved:
                raise ValueError(f"unknown TrainConfig field {k!r}")
            old = saved[k]
            if (list(v) if isinstance(v, tuple) else v) != old:
                raise ValueError(
                    f"{k} is {old!r} in the run being resumed and cannot change "
                    f"on --resume (got {v!r}); start a new run to change it"
                )
        changes = {k: v for k, v in overrides.items() if k in RESUME_OVERRIDABLE}
        if (
            changes.get("real") is not None
            and "stage" not in changes
            and "stage2_start" not in changes
            and saved.get("stage", 1) == 1
            and saved.get("stage2_start") is None
        ):
            # Real images added to a stage-1 run: stage 2 starts where the run stands.
            changes["stage2_start"] = int(state["step"])
        gone = saved.get("val_meshes")
        if "val_meshes" not in changes and gone is not None and not Path(gone).is_dir():
            raise ValueError(
                f"the run validates on {gone!r}, which is no longer a folder: give "
                f"its new place with --val-meshes DIR, or stop validating with --no-val"
            )
        config = TrainConfig.from_dict(saved, **{**changes, "out": os.fspath(path.parent)})
        model_config = OrbitNetConfig.from_dict(state["model_config"])
        trainer = cls(config, model_config, data=data, real_data=real_data, hooks=hooks, resume=state)
        if config.lr != saved.get("lr", config.lr):
            trainer._rebase_lr(config.lr)
        return trainer

    def _rebase_lr(self, lr: float) -> None:
        """Continue the schedule from a new initial rate: the rate now is ``lr`` times the decay
        the run has reached (a lower rate for a last phase of a run, for example)."""
        factor = self.config.lr_decay ** (self.scheduler.last_epoch // self.config.lr_decay_every)
        self.scheduler.base_lrs = [lr for _ in self.optimizer.param_groups]
        for group in self.optimizer.param_groups:
            group["initial_lr"] = lr
            group["lr"] = lr * factor
        self.scheduler._last_lr = [group["lr"] for group in self.optimizer.param_groups]
        if self.dist.is_main:
            print(
                f"orbitnet: learning rate rebased to {lr:g} (now {lr * factor:g} after the schedule's decay so far)",
                file=sys.stderr,
            )

    def load_state(self, state: Dict[str, Any]) -> None:
        """Restore model, optimiser, schedule, step, history, the ``init`` provenance and RNG / data
        states."""
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.scheduler.load_state_dict(state["scheduler"])
        self.step = int(state["step"])
        self.history = list(state.get("history", []))
        self.val_history = list(state.get("val_history", []))
        self.elapsed = float(state.get("elapsed_s", 0.0))
        self.init_source = state.get("init")
        self.batches_read = {"data": 0, "real_data": 0, **state.get("batches_read", {})}
        ranks = state.get("ranks", [])
        if self.dist.rank < len(ranks) and len(ranks) == self.dist.world_size:
            mine = ranks[self.dist.rank]
            self._pending_rng = mine["rng"]  # applied once the data iterators exist
            for source, key in ((self.data, "data"), (self.real_data, "real_data")):
                if mine.get(key) is not None and hasattr(source, "load_state_dict"):
                    source.load_state_dict(mine[key])
        elif self.dist.is_main:
            print(
                f"orbitnet: note: the checkpoint was written by {len(ranks)} process(es), "
                f"this run has {self.dist.world_size}: the random number generators start "
                "afresh",
                file=sys.stderr,
            )
        # Sources whose batch g depends only on (seed, rank, g) continue after the last batch
        # read, however many DataLoader workers had prefetched beyond it.
        for source, key in ((self.data, "data"), (self.real_data, "real_data")):
            if hasattr(source, "skip_to"):
                source.skip_to(self.batches_read[key])
        self.resumed = True

    # ---- checkpoints ----------------------------------------------------------------------

    def state_dict(self, gather: bool = True) -> Dict[str, Any]:
        """Everything a checkpoint holds (on rank 0; other ranks contribute their RNG states).

        Plain types only (tensors, numbers, strings, lists, tuples, dicts), for
        ``weights_only=True`` reading. ``gather`` False: this rank's RNG states alone, without the
        collective call (a run cut short).
        """
        mine = {
            "rng": rng_state(),
            "data": self.data.state_dict() if hasattr(self.data, "state_dict") else None,
            "real_data": (self.real_data.state_dict() if hasattr(self.real_data, "state_dict") else None),
        }
        return {
            "format": CHECKPOINT_FORMAT,
            "orbitnet_version": __version__,
            "step": self.step,
            "model": self.model.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "scheduler": self.scheduler.state_dict(),
            "model_config": self.model.config.to_dict(),
            "train_config": self.config.to_dict(),
            "ranks": all_gather(mine, self.dist) if gather else [mine],
            "history": list(self.history),
            "val_history": list(self.val_history),
            "batches_read": dict(self.batches_read),
            "elapsed_s": self.elapsed,
            "world_size": self.dist.world_size,
            "init": self.init_source,
        }

    def save_checkpoint(self, periodic: bool = False, gather: bool = True) -> Optional[Path]:
        """Write ``last.pt`` (and ``step_XXXXXXX.pt`` if ``periodic``, of which the newest
        ``config.keep_checkpoints`` stay) atomically; rank 0 only.

        Every rank must call it (the RNG states are gathered) unless ``gather`` is False.
        Returns the path of ``last.pt`` (``None`` on other ranks).
        """
        state = self.state_dict(gather=gather)
        if not self.dist.is_main:
            return None
        keep = self.config.keep_checkpoints if periodic else 0
        self.checkpoint = write_checkpoint(state, self.run_dir, keep=keep)
        return self.checkpoint

    # ---- the loop -------------------------------------------------------------------------

    def fit(self) -> TrainResult:
        """Train until ``config.steps``, or until SIGINT / SIGTERM / KeyboardInterrupt.

        Calls the hooks (:class:`HookBase`) around each step. On a signal the current step
        finishes, a checkpoint is written and the result says which signal stopped the run; a
        second signal raises ``KeyboardInterrupt`` at once (a checkpoint is still written unless
        it struck inside the parameter update).
        """
        if self.step >= self.config.steps:
            return TrainResult(self.step, None, None)
        self._prepare_run_dir()
        self._open_streams()
        self._new_session()
        try:
            self._call_hooks("before_train")
            try:
                while self.step < self.config.steps:
                    if any_rank(self.stop_request is not None, self.dist, self.device):
                        # A rank that got no signal itself stops with the others.
                        self.stopped_by = self.stop_request or "SIGTERM"
                        break
                    self._call_hooks("before_step")
                    self.run_step()
                    self._call_hooks("after_step")
            except KeyboardInterrupt:
                if self._updating:  # the parameters may be half updated: keep last.pt
                    self._updating = False
                    raise
                self.stopped_by, self.interrupted = "KeyboardInterrupt", True
            self._call_hooks("after_train")
            return TrainResult(self.step, self.stopped_by, self.checkpoint)
        finally:
            try:
                self._close_hooks()
            finally:
                self._close_streams()

    def run_step(self) -> None:
        """One iteration: read the batches, update the parameters, count it in :attr:`meter`."""
        t0 = time.perf_counter()
        stage = self.config.stage_at(self.step)
        batch, real = self._next_batches(stage)
        pin = self.device.type == "cuda"
        batch = batch.to(self.device, non_blocking=pin)
        real = None if real is None else real.to(self.device, non_blocking=pin)
        if self.config.memory_format == "channels_last":  # the network's layout for its inputs too
            batch, real = _channels_last(batch), None if real is None else _channels_last(real)
        data_s = time.perf_counter() - t0
        terms, out = self._train_step(batch, real, stage)
        self.meter.add(terms, data_s)
        self.last_batch, self.last_output = batch, out

    def _prepare_run_dir(self) -> None:
        if not self.dist.is_main:
            return
        self.run_dir.mkdir(parents=True, exist_ok=True)
        if not self.resumed and (self.run_dir / "last.pt").exists():
            raise ValueError(
                f"{os.fspath(self.run_dir)!r} already holds a run (last.pt): resume "
                "it with --resume, or choose another --out"
            )
        if self.init_source is not None and not self.resumed:
            with atomic_write(self.run_dir / "init.json") as f:  # beside metrics.csv: where the weights came from
                f.write(json.dumps(self.init_source, indent=2) + "\n")

    def _open_streams(self) -> None:
        """The data iterators of the session, then the RNG states of the checkpoint being resumed
        (after the loaders: they must not shift the RNGs)."""
        cfg = self.config
        self._stream_seed = int(np.random.SeedSequence([cfg.seed, self.dist.rank, self.step]).generate_state(1)[0])
        self._batches = batch_iterator(self.data, cfg.workers, self.device.type == "cuda", self._stream_seed)
        self._real_batches = None  # opened when stage 2 first needs it
        if self._pending_rng is not None:
            set_rng_state(self._pending_rng)
            self._pending_rng = None

    def _close_streams(self) -> None:
        for it in (self._batches, self._real_batches):
            close_batches(it)
        self._batches = self._real_batches = None
        self.last_batch = self.last_output = None

    def _next_batches(self, stage: int) -> Tuple[OrbitBatch, Optional[OrbitBatch]]:
        """The step's rendered batch, and in stage 2 its real one (when real data is given)."""
        try:
            batch = next(self._batches)
            real = None
            if stage == 2 and self.real_data is not None:
                if self._real_batches is None:
                    self._real_batches = batch_iterator(
                        self.real_data, min(self.config.workers, 1), self.device.type == "cuda", self._stream_seed + 1
                    )
                real = next(self._real_batches)
        except Exception as e:  # a bad file, a broken worker: keep what was trained
            raise self._data_error(e) from e
        return batch, real

    def _train_step(
        self, batch: OrbitBatch, real: Optional[OrbitBatch], stage: int
    ) -> Tuple[Dict[str, float], OrbitNetOutput]:
        self.optimizer.zero_grad(set_to_none=True)
        total, terms, out = self.objective(batch, real, stage, self.config.anchor_weight_at(self.step))
        if not math.isfinite(terms["total"]):
            last = self.run_dir / "last.pt"
            where = (
                f"the last saved state is in {os.fspath(last)} (--resume it with a lower --lr)"
                if last.is_file()
                else "no checkpoint was written yet"
            )
            values = ", ".join(f"{k} {v:.4g}" for k, v in terms.items())
            raise DivergedError(
                f"the loss is not finite at step {self.step + 1} ({values}): the "
                f"run diverged, often from a learning rate too high; {where}"
            )
        total.backward()
        self._updating = True
        self.optimizer.step()
        self.scheduler.step()
        self.step += 1
        # Counted with the update: a batch whose step never completed is read again on resume.
        self.batches_read["data"] += 1
        self.batches_read["real_data"] += real is not None
        self._updating = False
        return terms, out

    def _data_error(self, e: Exception) -> TrainingError:
        """A :class:`TrainingError` for a failure to read a batch, after saving the state: the
        model has not seen the batch, so everything trained so far is kept for ``--resume``
        (the session ends as cut short: the hooks' ``after_train`` with :attr:`interrupted`)."""
        what = worker_message(e)
        saved = ""
        if self.step > 0 and not self.dist.enabled:  # other ranks would wait in a collective
            self.interrupted = True
            try:
                self._call_hooks("after_train")
                if self.checkpoint is not None:
                    saved = (
                        f"; the state at step {self.step} is saved in {os.fspath(self.checkpoint)} "
                        "(fix the data and --resume)"
                    )
            except Exception as save_error:  # report the data error, not this one
                saved = f"; saving a checkpoint failed too: {worker_message(save_error)}"
        return TrainingError(f"reading training data failed before step {self.step + 1}: {what}{saved}")


def _channels_last(batch: OrbitBatch) -> OrbitBatch:
    layout = torch.channels_last
    return dataclasses.replace(
        batch, x1=batch.x1.contiguous(memory_format=layout), x2=batch.x2.contiguous(memory_format=layout)
    )


def _mesh_files(folder: str) -> List[Path]:
    """The mesh files of a folder, or none: the validation hook reports a folder without meshes."""
    try:
        return find_meshes(folder)
    except ValueError:
        return []
