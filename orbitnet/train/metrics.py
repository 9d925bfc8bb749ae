"""The metrics of a run: the :class:`Meter` that the loop fills each step, the hook that turns it
into rows of ``trainer.history`` (:class:`MetricsHook`), and the writers of those rows
(EventWriter-style: :class:`CSVHook` for ``metrics.csv`` and ``validation.csv``,
:class:`TensorBoardHook` for ``RUN_DIR/tb``).
"""

from __future__ import annotations

import csv
import math
import os
import time
import warnings
from pathlib import Path
from typing import Dict, Optional, Sequence

import torch

from ..io import atomic_write
from .config import METRIC_COLUMNS, VALIDATION_COLUMNS
from .dist import all_mean
from .hooks import HookBase

__all__ = ["Meter", "MetricsHook", "CSVHook", "TensorBoardHook", "csv_row", "summary_writer"]


class Meter:
    """Sums of the loss terms and timings since the last metrics row."""

    KEYS = ("total", "recon", "radius", "pair", "anchor", "real_total", "real_radius", "real_pair")

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.sums = dict.fromkeys(self.KEYS, 0.0)
        self.real_steps = 0
        self.steps = 0
        self.data_s = 0.0
        self.t0 = time.perf_counter()

    def add(self, terms: Dict[str, float], data_s: float) -> None:
        """Count one step: its loss terms and the seconds it waited for data."""
        for k in self.KEYS:
            if k in terms:
                self.sums[k] += terms[k]
        self.real_steps += "real_total" in terms
        self.steps += 1
        self.data_s += data_s

    def means(self) -> Dict[str, float]:
        """Mean of each term over the steps counted (the real-pair terms over the steps that had
        real pairs; NaN if none did)."""
        n = max(self.steps, 1)
        m = {k: self.sums[k] / n for k in ("total", "recon", "radius", "pair", "anchor")}
        for k in ("real_total", "real_radius", "real_pair"):
            m[k] = self.sums[k] / self.real_steps if self.real_steps else float("nan")
        return m

    def samples_per_s(self, per_step: int) -> float:
        """Throughput since the last reset, for ``per_step`` samples a step."""
        return self.steps * per_step / max(time.perf_counter() - self.t0, 1e-9)


class MetricsHook(HookBase):
    """Every ``every`` steps (0: never), at the last step and at the end of the session, the
    meter becomes a row of ``trainer.history`` (the columns of :data:`METRIC_COLUMNS`).

    The loss terms and the data wait are averaged over the steps and the ranks, so every rank
    runs it (a collective call); only rank 0 keeps the row.
    """

    def __init__(self, every: int) -> None:
        self.every = every

    def after_step(self) -> None:
        t = self.trainer
        if (self.every and t.step % self.every == 0) or t.step >= t.config.steps:
            self.log()

    def after_train(self) -> None:
        if self.trainer.meter.steps:
            self.log(collective=not self.trainer.interrupted)

    def log(self, collective: bool = True) -> None:
        """Make the row of the steps counted since the last one, and start a new one."""
        t, meter = self.trainer, self.trainer.meter
        m = meter.means()
        seconds = max(time.perf_counter() - meter.t0, 1e-9)
        values = torch.tensor([m[k] for k in Meter.KEYS] + [meter.data_s / seconds], dtype=torch.float64)
        if collective:
            values = all_mean(values.to(t.device), t.dist).cpu()
        t.elapsed += seconds
        row = {
            "step": t.step,
            "stage": t.config.stage_at(t.step - 1),
            "lr": t.scheduler.get_last_lr()[0],
            "anchor_weight": t.config.anchor_weight_at(t.step - 1),  # in force at the row's last step
            **{k: float(v) for k, v in zip(Meter.KEYS, values[:-1])},
            "samples_per_s": meter.steps * t.config.batch_size * t.dist.world_size / seconds,
            "data_wait": float(values[-1]),
            "elapsed_s": t.elapsed,
        }
        meter.reset()
        if t.dist.is_main:
            t.history.append(row)


def csv_row(row: Dict[str, float], columns: Sequence[str] = METRIC_COLUMNS) -> Dict[str, str]:
    """A history row as CSV fields: NaN empty, counts as integers, the rest to 6 significant digits."""
    out = {}
    for k in columns:
        v = row.get(k, float("nan"))
        if isinstance(v, float) and math.isnan(v):
            out[k] = ""
        elif k in ("step", "stage", "pairs"):
            out[k] = str(int(v))
        else:
            out[k] = f"{v:.6g}"
    return out


class CSVHook(HookBase):
    """A CSV file of the run folder holding the rows of one of the trainer's histories.

    Rewritten (atomically) from the history when the session starts, so rows logged after the
    checkpoint being resumed are dropped; rows added since are appended after each step and at
    the end. An empty history writes the header alone if ``keep_empty``, else nothing.

    Parameters
    ----------
    filename : str
        In the run folder: ``"metrics.csv"``, ``"validation.csv"``.
    columns : sequence of str
    rows : str
        The trainer's attribute holding the rows: ``"history"``, ``"val_history"``.
    keep_empty : bool
    """

    def __init__(self, filename: str, columns: Sequence[str], rows: str = "history", keep_empty: bool = True) -> None:
        self.filename, self.columns, self.rows, self.keep_empty = filename, tuple(columns), rows, keep_empty
        self.written = 0

    @property
    def path(self) -> Path:
        return self.trainer.run_dir / self.filename

    def before_train(self) -> None:
        rows = getattr(self.trainer, self.rows)
        self.written = len(rows)
        if rows or self.keep_empty:
            with atomic_write(self.path, newline="") as f:
                w = csv.DictWriter(f, self.columns)
                w.writeheader()
                for row in rows:
                    w.writerow(csv_row(row, self.columns))

    def after_step(self) -> None:
        new = getattr(self.trainer, self.rows)[self.written :]
        if new:
            with open(self.path, "a", newline="") as f:
                w = csv.DictWriter(f, self.columns)
                for row in new:
                    w.writerow(csv_row(row, self.columns))
            self.written += len(new)

    after_train = after_step


def summary_writer(log_dir: Path, purge_step: Optional[int]):
    """A TensorBoard ``SummaryWriter``, or ``None`` when tensorboard is not importable."""
    try:
        with warnings.catch_warnings():
            # Known deprecation notices of tensorboard's own imports in some releases.
            warnings.filterwarnings(
                "ignore", category=DeprecationWarning, module=r"(tensorboard|google\.protobuf|pkg_resources)"
            )
            from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        return None
    return SummaryWriter(log_dir=os.fspath(log_dir), purge_step=purge_step)


class TensorBoardHook(HookBase):
    """TensorBoard event files in ``RUN_DIR/tb`` (rank 0), nothing if tensorboard does not import.

    The rows of ``trainer.history`` as they are made (``loss/*`` where finite, ``train/lr``,
    ``train/stage``, ``train/samples_per_s``, ``train/data_wait``) and those of
    ``trainer.val_history`` (``validation/*``). A resumed session purges the events after its
    checkpoint's step.
    """

    def __init__(self) -> None:
        self.writer = None
        self.written = self.val_written = 0

    def before_train(self) -> None:
        t = self.trainer
        self.writer = summary_writer(t.run_dir / "tb", purge_step=t.step if t.resumed else None)
        self.written, self.val_written = len(t.history), len(t.val_history)

    def after_step(self) -> None:
        if self.writer is None:
            return
        t, tb = self.trainer, self.writer
        for row in t.history[self.written :]:
            for k in Meter.KEYS:
                if math.isfinite(row[k]):
                    tb.add_scalar(f"loss/{k}", row[k], row["step"])
            for k in ("lr", "stage", "samples_per_s", "data_wait"):
                tb.add_scalar(f"train/{k}", row[k], row["step"])
            tb.flush()
        for row in t.val_history[self.val_written :]:
            for k in VALIDATION_COLUMNS[2:]:
                tb.add_scalar(f"validation/{k}", row[k], row["step"])
            tb.flush()
        self.written, self.val_written = len(t.history), len(t.val_history)

    after_train = after_step

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None
