"""Checkpoints and model files: their formats, atomic writing, safe reading, export, devices.

Training (:mod:`orbitnet.train`) and inference (:mod:`orbitnet.pose`) both read and write through
this module, so a file has one meaning everywhere. Two formats:

* a **training checkpoint** (``RUN/last.pt``, ``RUN/step_XXXXXXX.pt``; ``format`` =
  :data:`CHECKPOINT_FORMAT`): model, optimiser, schedule, step, both configurations, RNG states,
  data-stream positions and the metrics history, everything ``--resume`` needs;
* a **model file** (``format`` = :data:`MODEL_FORMAT`, written by :func:`export_model`): the
  float32 weights, both configurations and provenance, for inference.

**Model files are not code.** Every file is read with ``torch.load(..., weights_only=True)``
only: tensors, numbers, strings and containers of them. A file that holds any other pickled
object is refused (:class:`CheckpointError`) before anything of it runs; there is no fallback to
full unpickling. Everything this package writes keeps to those plain types.
"""

from __future__ import annotations

import os
import pickle
import re
import shutil
from pathlib import Path
from typing import Any, Dict, Optional, Union

import numpy as np
import torch

from ._version import __version__
from .io import atomic_path
from .model import OrbitNet, OrbitNetConfig

__all__ = [
    "CHECKPOINT_FORMAT",
    "MODEL_FORMAT",
    "DEFAULT_MODEL",
    "CheckpointError",
    "ModelNotFoundError",
    "resolve_device",
    "torch_device",
    "save_checkpoint_atomic",
    "link_atomic",
    "checkpoint_path",
    "read_file",
    "load_checkpoint",
    "is_training_checkpoint",
    "load_model",
    "export_model",
]

#: Identifies a training checkpoint (and its layout version).
CHECKPOINT_FORMAT = "orbitnet-train-checkpoint/1"
#: Identifies a model-only file written by :func:`export_model`.
MODEL_FORMAT = "orbitnet-model/1"
#: Where the model shipped with the package lives (``load_model(None)`` reads it).
DEFAULT_MODEL = Path(__file__).resolve().parent / "models" / "default.pt"

PathLike = Union[str, os.PathLike]

_STATE_KEYS = ("model", "model_state", "model_state_dict", "state_dict")
_CONFIG_KEYS = ("model_config", "config", "orbitnet_config")


class CheckpointError(RuntimeError):
    """A checkpoint or model file that cannot be read as an :class:`~orbitnet.model.OrbitNet`."""


class ModelNotFoundError(CheckpointError, FileNotFoundError):
    """No checkpoint at the given path, or no model shipped with the package.

    Both a :class:`RuntimeError` (through :class:`CheckpointError`) and a
    :class:`FileNotFoundError`, so either may be caught.
    """


# -- devices -----------------------------------------------------------------------------------


def resolve_device(device: str = "auto", local_rank: int = 0) -> torch.device:
    """The torch device for a ``TrainConfig.device`` string.

    ``"auto"`` is CUDA when ``torch.cuda.is_available()``, else CPU; ``"cuda"`` (and ``"auto"``
    on CUDA) pick ``cuda:local_rank``, the GPU of this rank under ``torchrun``.
    """
    if not isinstance(device, str):
        raise ValueError(f"device must be 'auto', 'cpu', 'cuda' or 'cuda:N', got {device!r}")
    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    if device == "cpu":
        return torch.device("cpu")
    if device == "cuda" or device.startswith("cuda:"):
        if not torch.cuda.is_available():
            raise ValueError(
                f"device {device!r} was asked for but CUDA is not available "
                "(torch.cuda.is_available() is False); use the CPU (device 'cpu')"
            )
        index = local_rank if device == "cuda" else device.split(":", 1)[1]
        try:
            index = int(index)
        except ValueError:
            raise ValueError(f"device must be 'cuda:N' with an integer N, got {device!r}") from None
        count = torch.cuda.device_count()
        if not 0 <= index < count:
            raise ValueError(f"device cuda:{index} does not exist: {count} CUDA device(s) visible")
        return torch.device("cuda", index)
    raise ValueError(f"device must be 'auto', 'cpu', 'cuda' or 'cuda:N', got {device!r}")


def torch_device(device: Union[str, int, torch.device]) -> torch.device:
    """A torch device for inference from ``"auto"``, ``"cpu"``, ``"cuda"`` (the current CUDA device,
    as torch has it), ``"cuda:N"`` or an int N (checked: CUDA present, the index visible), or any
    other name torch knows; ``ValueError`` otherwise."""
    if isinstance(device, (int, np.integer)) and not isinstance(device, bool):
        device = f"cuda:{int(device)}"
    name = str(device) if isinstance(device, torch.device) else device
    if not isinstance(name, str):
        raise ValueError(f"device must be a string, an int or a torch.device, got {device!r}")
    if name in ("auto", "cpu", "cuda") or name.startswith("cuda:"):
        current = torch.cuda.current_device() if name in ("auto", "cuda") and torch.cuda.is_available() else 0
        return resolve_device(name, local_rank=current)
    try:
        return torch.device(name)
    except RuntimeError:
        raise ValueError(
            f"device must be 'auto', 'cpu', 'cuda', 'cuda:N' or another torch device, got {device!r}"
        ) from None


# -- writing -----------------------------------------------------------------------------------


def save_checkpoint_atomic(state: Dict[str, Any], path: PathLike) -> Path:
    """``torch.save(state)`` to ``path`` atomically: written to a temporary file, fsynced, renamed.

    The folder is fsynced so the rename survives a crash. If anything fails, the temporary file
    is removed and ``path`` keeps its old content.
    """
    path = Path(path)
    with atomic_path(path, durable=True) as tmp:
        with open(tmp, "wb") as f:
            torch.save(state, f)
            f.flush()
            os.fsync(f.fileno())
    return path


def link_atomic(src: Path, dst: Path) -> None:
    """``dst`` becomes a second name of ``src``'s content (a hard link, else a copy), atomically."""
    with atomic_path(dst, durable=True) as tmp:
        try:
            os.link(src, tmp)
        except OSError:
            shutil.copyfile(src, tmp)


# -- reading -----------------------------------------------------------------------------------


def read_file(path: PathLike, map_location="cpu") -> Any:
    """The object stored in a checkpoint or model file, read with ``weights_only=True`` only.

    Raises
    ------
    CheckpointError
        When the file holds pickled objects other than tensors and plain values (refused without
        running them), or is damaged, truncated or not a torch file.
    """
    p = Path(path)
    try:
        return torch.load(p, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as e:
        blocked = _blocked_global(str(e))
        if blocked is None:  # not a refused object: the bytes are not a pickle torch can read
            raise _DamagedFile(
                f"{os.fspath(p)}: cannot read the checkpoint ({_DAMAGED}): {_first_line(e)}",
                detail=f"{type(e).__name__}: {_first_line(e)}",
            ) from None
        raise CheckpointError(
            f"{os.fspath(p)}: refused: the file holds a pickled object other than tensors and plain values "
            f"({blocked}), which could run code when loaded; orbitnet reads model files and checkpoints as "
            "data only (torch.load with weights_only=True)"
        ) from None
    except Exception as e:  # torch's reader fails on garbage with any error (KeyError, EOFError, ...)
        raise _DamagedFile(
            f"{os.fspath(p)}: cannot read the checkpoint ({_DAMAGED}): {type(e).__name__}: {e}",
            detail=f"{type(e).__name__}: {e}",
        ) from None


def _first_line(e: BaseException) -> str:
    lines = [line.strip() for line in str(e).splitlines() if line.strip()]
    return (
        lines[-2]
        if len(lines) >= 2 and lines[-1].startswith("Check the documentation")
        else (lines[0] if lines else type(e).__name__)
    )


def _blocked_global(message: str) -> Optional[str]:
    """The refused global named by torch's weights-only error (``posix.system``), or None."""
    m = re.search(r"GLOBAL ([\w.]+)", message)
    return f"a reference to {m.group(1)}" if m else None


_DAMAGED = "damaged, truncated or not a torch file"


class _DamagedFile(CheckpointError):
    def __init__(self, message: str, detail: str):
        super().__init__(message)
        self.detail = detail


def checkpoint_path(run: PathLike) -> Path:
    """The checkpoint that ``--resume RUN`` reads: ``RUN/last.pt``, or ``RUN`` if it is a file."""
    run = Path(run)
    if run.is_file():
        return run
    if not run.is_dir():
        raise ValueError(f"cannot resume from {os.fspath(run)!r}: no such run folder or file")
    last = run / "last.pt"
    if not last.is_file():
        raise ValueError(f"cannot resume from {os.fspath(run)!r}: it holds no checkpoint (last.pt)")
    return last


def load_checkpoint(run: PathLike) -> Dict[str, Any]:
    """Read a training checkpoint (a run folder's ``last.pt``, or a checkpoint file), on CPU.

    Raises ``ValueError`` naming the file when it is not a readable training checkpoint (a model
    file, a file holding code, a damaged file).
    """
    path = checkpoint_path(run)
    try:
        state = read_file(path)
    except _DamagedFile as e:
        raise ValueError(f"{os.fspath(path)!r} is not a readable checkpoint ({_DAMAGED}): {e.detail}") from None
    except CheckpointError as e:  # refused: it holds code
        raise ValueError(str(e)) from None
    if isinstance(state, dict) and state.get("format") == MODEL_FORMAT:
        raise ValueError(
            f"{os.fspath(path)!r} is a model written by `orbitnet export` (the weights "
            "alone): it cannot be resumed; resume the run folder it was exported from"
        )
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{os.fspath(path)!r} is not an orbitnet training checkpoint")
    return state


def is_training_checkpoint(path: PathLike) -> bool:
    """Whether ``path`` is a readable training checkpoint."""
    try:
        load_checkpoint(path)
    except ValueError:
        return False
    return True


def _no_model_message(path: Path, shipped: bool) -> str:
    how = (
        "train one with `orbitnet train` (see `orbitnet train --help`) and pass its checkpoint "
        "(--checkpoint CKPT on the command line, PoseEstimator.from_checkpoint(CKPT) in Python)"
    )
    if shipped:
        return f"no model is shipped with this installation of orbitnet ({path} is missing): {how}"
    return f"checkpoint {path} does not exist: {how}"


def _model_file(path: Optional[PathLike]) -> Path:
    shipped = path is None
    p = DEFAULT_MODEL if shipped else Path(path)
    if p.is_dir() and (p / "last.pt").is_file():
        p = p / "last.pt"
    if p.is_dir():
        raise ModelNotFoundError(
            f"checkpoint {p} is a folder without last.pt: give a checkpoint file, or a run folder of `orbitnet train`"
        )
    if not p.is_file():
        raise ModelNotFoundError(_no_model_message(p, shipped))
    return p


def _model_parts(p: Path, ckpt: Any):
    if not isinstance(ckpt, dict):
        raise CheckpointError(f"{p}: expected a checkpoint dict, got {type(ckpt).__name__}")
    config = next((ckpt[k] for k in _CONFIG_KEYS if k in ckpt), None)
    state = next((ckpt[k] for k in _STATE_KEYS if k in ckpt), None)
    if not isinstance(config, (dict, OrbitNetConfig)) or not isinstance(state, dict):
        raise CheckpointError(
            f"{p}: not an orbitnet checkpoint (needs a model state dict under one of "
            f"{list(_STATE_KEYS)} and the OrbitNetConfig under one of "
            f"{list(_CONFIG_KEYS)}; found keys {sorted(map(str, ckpt))})"
        )
    try:
        cfg = config if isinstance(config, OrbitNetConfig) else OrbitNetConfig.from_dict(dict(config))
    except (TypeError, ValueError) as e:
        raise CheckpointError(f"{p}: bad model configuration: {e}") from None
    clean = {}
    for k, v in state.items():
        for prefix in ("module.", "_orig_mod."):
            while k.startswith(prefix):
                k = k[len(prefix) :]
        clean[k] = v
    return cfg, clean


def load_model(path: Optional[PathLike] = None, device: Union[str, torch.device] = "auto") -> OrbitNet:
    """An :class:`~orbitnet.model.OrbitNet` from a checkpoint or model file, in eval mode.

    Reads the checkpoints that ``orbitnet train`` writes (a run folder means its ``last.pt``),
    and model-only files: a dict holding the model's state dict (under ``model``,
    ``model_state``, ``model_state_dict`` or ``state_dict``) and its
    :class:`~orbitnet.model.OrbitNetConfig` as a dict (under ``model_config`` or ``config``).
    Prefixes left by DistributedDataParallel (``module.``) and ``torch.compile``
    (``_orig_mod.``) are removed. Files are read as data only (see the module's docstring).

    Parameters
    ----------
    path : str or PathLike, optional
        A checkpoint file or a training run folder. ``None``: the model shipped with the
        package, :data:`DEFAULT_MODEL`.
    device : str, int or torch.device
        ``"auto"`` (default: CUDA when present, as on the command line), ``"cpu"``, ``"cuda"``,
        ``"cuda:N"``, ...

    Raises
    ------
    ModelNotFoundError
        When the file does not exist (the message says how to train a model).
    CheckpointError
        When the file is not a readable OrbitNet checkpoint, or holds objects other than data.
    """
    device = torch_device(device)  # before reading: a missing GPU is not a damaged checkpoint
    p = _model_file(path)
    cfg, state = _model_parts(p, read_file(p, map_location=device))
    model = OrbitNet(cfg)
    try:
        model.load_state_dict(state)
    except RuntimeError as e:
        raise CheckpointError(f"{p}: the weights do not fit the saved configuration: {e}") from None
    return model.to(device).eval()


def export_model(run: PathLike, path: PathLike, note: Optional[str] = None, provenance: bool = True) -> Path:
    """Write the model of a training checkpoint alone, for inference (``orbitnet export``).

    Keeps the weights (float32), both configurations, the step, the training time and the last
    logged metrics, and drops what only resuming needs (optimiser, schedule, RNG states, history):
    for the ``cpu`` preset 12 MB against 24 MB. :func:`load_model` reads it. Written atomically.

    Parameters
    ----------
    run : str or PathLike
        A run folder (its ``last.pt``) or a checkpoint file.
    path : str or PathLike
        The model file to write.
    note : str, optional
        Free text stored with the model (e.g. the command that trained it).
    provenance : bool
        Store :func:`orbitnet.model_card.training_provenance` of the run under ``provenance``: the
        training meshes hashed, their families and licences, the split file's hash, the
        background photographs, the exporting code's commit (default True).
    """
    source = Path(run)
    if source.is_dir():
        source = source / "last.pt"
    if not source.is_file():
        raise ValueError(
            f"{os.fspath(run)}: no checkpoint to export (give a run folder holding last.pt, or a checkpoint file)"
        )
    ckpt = load_checkpoint(source)
    out = Path(path)
    if out.is_dir():
        raise ValueError(
            f"{os.fspath(out)}: is a folder; give the model file to write (e.g. {os.fspath(out / 'model.pt')})"
        )
    if out.exists() and (out.resolve() == source.resolve() or is_training_checkpoint(out)):
        raise ValueError(
            f"{os.fspath(out)}: will not overwrite a training checkpoint (it holds the "
            "optimiser and RNG states that --resume needs); write the model to another file"
        )
    history = ckpt.get("history") or []
    state = {
        "format": MODEL_FORMAT,
        "orbitnet_version": __version__,
        "step": ckpt["step"],
        "elapsed_s": ckpt.get("elapsed_s"),
        "model": {k: v.float() if v.is_floating_point() else v for k, v in ckpt["model"].items()},
        "model_config": ckpt["model_config"],
        "train_config": ckpt["train_config"],
        "last_metrics": history[-1] if history else None,
        "init": ckpt.get("init"),  # the model file a fine-tuned run started from (path, sha256, ...), or None
        "note": note,
    }
    if provenance:
        from .model_card import training_provenance

        state["provenance"] = training_provenance(ckpt["train_config"], ckpt.get("init"))
    return save_checkpoint_atomic(state, path)
