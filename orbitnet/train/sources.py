"""The data sources of a run: building them from a :class:`TrainConfig`, checking them against
the model, and reading them (through a ``DataLoader`` when they are torch ``IterableDataset``\\ s).
"""

from __future__ import annotations

import functools
import signal
from pathlib import Path
from typing import Any, Dict, Iterable, Iterator, Optional

import numpy as np
import torch

from ..batch import OrbitBatch
from ..model import OrbitNetConfig
from .config import TrainConfig
from .dist import DistInfo

__all__ = [
    "make_data",
    "make_real_data",
    "check_protocol",
    "check_source",
    "batch_iterator",
    "close_batches",
    "worker_message",
]

_ONE_PROCESS = DistInfo()  # the default place: rank 0 of 1


#: TrainConfig fields that LiveOrbitData takes under the same names, as they are.
_LIVE_OPTIONS = (
    "meshes",
    "procedural",
    "procedural_version",
    "mesh_share",
    "shape_jitter",
    "color_shuffle",
    "deform",
    "mirror",
    "deform_variants",
    "cross_pairs",
    "elevations",
    "antialias",
)


def _run_place(config: TrainConfig, model_config: OrbitNetConfig, dist: DistInfo) -> dict:
    """The options every data source of a run takes: its batch size, orbit length, seed and this rank's place."""
    return dict(
        batch_size=config.batch_size, K=model_config.K, seed=config.seed, rank=dist.rank, world_size=dist.world_size
    )


def make_data(config: TrainConfig, model_config: OrbitNetConfig, dist: DistInfo = _ONE_PROCESS) -> Iterable[OrbitBatch]:
    """The training data source of a run: live rendering, or a static dataset.

    ``orbitnet.data.LiveOrbitData`` (the default) or ``orbitnet.data.StaticOrbitData`` when
    ``config.dataset`` is set, yielding ``config.batch_size`` pairs with the
    ``model_config.decode_views`` orbit views that a step decodes, at the model's image size and
    ``K``; seeded by ``config.seed`` and given this rank's place so that ranks draw different
    pairs.
    """
    from .. import data

    common = dict(
        _run_place(config, model_config, dist),
        steps_per_batch=model_config.decode_views,
        backgrounds=config.backgrounds,
    )
    if config.dataset is not None:
        source = data.StaticOrbitData(config.dataset, **common)
        if source.size != model_config.image_size:
            raise ValueError(
                f"the dataset {config.dataset} holds {source.size}x{source.size} "
                f"views but the network takes {model_config.image_size}x"
                f"{model_config.image_size} images"
            )
        return source
    source = data.LiveOrbitData(
        **{name: getattr(config, name) for name in _LIVE_OPTIONS},
        augment=config.augment_options(),
        size=model_config.image_size,
        max_triangles=config.max_triangles or None,
        mesh_memory=config.mesh_memory or None,
        **common,
    )
    check_protocol(
        config,
        meshes=[s for s in source.sources if isinstance(s, Path)],
        backgrounds=source.backgrounds.paths if source.backgrounds is not None else [],
    )
    return source


def check_protocol(
    config: TrainConfig, meshes: Iterable[Path] = (), backgrounds: Iterable[Path] = (), val_meshes: Iterable[Path] = ()
) -> None:
    """Refuse data that the evaluation protocol keeps away from training (``docs/protocol.md``).

    Training meshes of the split's val or test body families and validation meshes of its train
    or test families (``config.split``; ``"none"`` skips this), and training backgrounds that
    are photographs of the evaluation's pool. Raises ``ValueError`` naming the files.
    """
    from ..sources.backgrounds import check_training_backgrounds
    from ..splits import load_split

    if config.split != "none":
        split = load_split(config.split)
        split.check_meshes(meshes, ("train",), "training (--meshes)")
        split.check_meshes(val_meshes, ("val",), "validation (--val-meshes)")
    backgrounds = list(backgrounds)
    check_training_backgrounds(backgrounds, pixels=len(backgrounds) <= 200)


def make_real_data(
    config: TrainConfig, model_config: OrbitNetConfig, dist: DistInfo = _ONE_PROCESS
) -> Optional[Iterable[OrbitBatch]]:
    """Stage 2's real labelled pairs from ``config.real`` (``None`` when not given).

    ``orbitnet.data.RealPairData``: batches with ``has_target`` False and no targets.
    """
    if config.real is None:
        return None
    from .. import data

    return data.RealPairData(config.real, size=model_config.image_size, **_run_place(config, model_config, dist))


def check_source(what: str, source, config: TrainConfig, model_config: OrbitNetConfig) -> None:
    """A data source that says its orbit length, batch size or image size must agree with the
    run: an orbit of another K would be read in the wrong angular steps without any error.

    Raises
    ------
    ValueError
        Naming ``what`` (``"data"``, ``"real_data"``), the attribute and both values.
    """
    if source is None:
        return
    for attr, want in (("K", model_config.K), ("batch_size", config.batch_size), ("size", model_config.image_size)):
        have = getattr(source, attr, None)
        if isinstance(have, (int, np.integer)) and not isinstance(have, bool) and have != want:
            raise ValueError(
                f"{what}: the source has {attr} = {have}, the run needs {want} "
                f"({'the model' if attr != 'batch_size' else 'the training config'}'s)"
            )


def _worker_init(inner, worker_id: int) -> None:
    # Ctrl-C in a terminal reaches the whole process group, and so does a SIGTERM from a job
    # scheduler or `pkill -f`: the workers leave both to the trainer, which stops after the current
    # step and shuts them down through the loader. A worker that died of the signal would make
    # torch's SIGCHLD handler raise inside the final checkpoint write, which then failed (seen when
    # stopping the shipped model's run; last.pt stayed intact because it is written atomically).
    # The workers still exit with the trainer: the loader's watchdog ends them if it dies.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if inner is not None:
        inner(worker_id)


def batch_iterator(source: Iterable[OrbitBatch], workers: int, pin: bool, seed: int) -> Iterator[OrbitBatch]:
    """An iterator over a source: through a DataLoader when it is a torch ``IterableDataset``.

    Parameters
    ----------
    source : iterable of OrbitBatch
        Read with ``DataLoader(batch_size=None)`` (batches as the source makes them) when it is an
        ``IterableDataset``, started with its ``multiprocessing_context`` attribute if it has one;
        workers ignore SIGINT and SIGTERM (the trainer handles them) and then run the source's
        ``worker_init_fn`` if it has one. Any other iterable is iterated directly.
    workers : int
        DataLoader worker processes (0: in this process).
    pin : bool
        Pin the batches' memory (for copies to CUDA).
    seed : int
        Seeds the workers' base seed through the loader's own generator: torch's global RNG is
        left as it is.
    """
    from torch.utils.data import DataLoader, IterableDataset

    if not isinstance(source, IterableDataset):
        return iter(source)
    generator = torch.Generator().manual_seed(seed)  # worker base seeds; leaves torch's RNG alone
    kwargs: Dict[str, Any] = {}
    if workers > 0:
        kwargs = dict(
            worker_init_fn=functools.partial(_worker_init, getattr(source, "worker_init_fn", None)),
            multiprocessing_context=getattr(source, "multiprocessing_context", None),
            prefetch_factor=2,
        )
    loader = DataLoader(source, batch_size=None, num_workers=workers, pin_memory=pin, generator=generator, **kwargs)
    return iter(loader)


def close_batches(batches) -> None:
    """Stop a DataLoader iterator's worker processes now (anything else: nothing to do).

    Dropping the iterator is not enough after an error: the exception's traceback keeps it
    alive, the interpreter's exit handler then terminates the workers with SIGTERM, which they
    ignore (see :func:`batch_iterator`), and waits for them forever. ``_shutdown_workers`` tells
    them to finish instead (a private method of torch's multi-process iterator; absent elsewhere).
    """
    shutdown = getattr(batches, "_shutdown_workers", None)
    if shutdown is not None:
        shutdown()


def worker_message(e: BaseException) -> str:
    """The one-line message of an exception, without the worker traceback that torch's
    DataLoader puts in front of errors raised in a worker process.

    ``ValueError`` and ``RenderError`` (errors about the input, which name the file and the
    reason) give their message alone; other exceptions are prefixed with their type's name.
    """
    name, text = type(e).__name__, str(e)
    if "Original Traceback" in text:
        # The traceback ends with "module.Type: message", the message possibly on several lines.
        lines = text.strip().splitlines()
        start = max(
            (
                i
                for i, ln in enumerate(lines)
                if not ln.startswith((" ", "\t"))
                and ": " in ln
                and ln.partition(": ")[0].replace(".", "").replace("_", "").isalnum()
            ),
            default=None,
        )
        if start is not None:
            head, _, rest = lines[start].partition(": ")
            name, text = head.rsplit(".", 1)[-1], "\n".join([rest, *lines[start + 1 :]])
        else:
            text = lines[-1]
    # Errors about the input already name the file and the reason.
    return text if name in ("ValueError", "RenderError") else f"{name}: {text}"
