"""What a figure was measured on: the body families of the meshes, the background pool, the model file.

* :func:`mesh_families`: the car (bootstrap group) of each evaluated mesh, its body family and
  split from a split file (:mod:`orbitnet.splits`), so that three liveries of one body count as
  one car in the intervals and the report says which split each mesh belongs to.
* :func:`eval_pool_dir`, :func:`open_background_pool`, :func:`describe_backgrounds`: the
  evaluation's own background pool (:data:`orbitnet.sources.backgrounds.EVAL_POOL`), where it is
  looked for, and the name a report gives a pool.
* :func:`model_provenance`: the provenance fields a model file carries (``format``, ``step``,
  ``note``, ``orbitnet_version``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

from .. import checkpoints
from ..backgrounds import BackgroundPool
from ..io import sha256_file
from ..sources.backgrounds import EVAL_POOL, SOURCES_MARK
from ..splits import DEFAULT_SPLIT, Split, load_split

__all__ = [
    "EVAL_POOL_ENV",
    "SKIMAGE_LABEL",
    "mesh_families",
    "eval_pool_dir",
    "open_background_pool",
    "describe_backgrounds",
    "model_provenance",
]

#: The environment variable naming the folder of the evaluation's background pool.
EVAL_POOL_ENV = "ORBITNET_EVAL_BACKGROUNDS"

#: How a report names scikit-image's photographs when they are behind the test views.
SKIMAGE_LABEL = "scikit-image photographs (training's pool: not disjoint)"

#: The provenance fields of a model file (:func:`orbitnet.checkpoints.export_model`), as reported:
#: ``provenance`` is what it was trained on (:func:`orbitnet.model_card.training_provenance`).
MODEL_FIELDS = ("format", "step", "note", "orbitnet_version", "init", "provenance")


def mesh_families(
    names: Sequence[str], split: str | os.PathLike | Split | None = DEFAULT_SPLIT
) -> Tuple[List[str], Dict]:
    """The car of each mesh for the bootstrap, and the split record of a report.

    Parameters
    ----------
    names : sequence of str
        The evaluated meshes (file paths, or names of in-memory meshes), in order.
    split : split name, path, :class:`orbitnet.splits.Split`, or None
        ``None``: every mesh is its own car.

    Returns
    -------
    cars : list of str
        One per mesh: its body family's name where the split file knows the mesh
        (:meth:`orbitnet.splits.Split.family_of_path`), else the mesh itself (made unique).
    record : dict
        ``{"name", "sha256", "unit", "meshes": {mesh: {"member", "family", "split"}}}``; the
        ``None`` fields of a mesh the split file does not know.
    """
    s = load_split(split) if split is not None and not isinstance(split, Split) else split
    cars, meshes = [], {}
    for m, name in enumerate(names):
        family = s.family_of_path(name, strict=False) if s is not None else None
        key = name if name not in meshes else f"{name} #{m}"
        meshes[key] = {
            "member": s.member_of_path(name) if family is not None else None,
            "family": family.name if family is not None else None,
            "split": family.split if family is not None else None,
        }
        cars.append(family.name if family is not None else key)
    known = sum(1 for r in meshes.values() if r["family"] is not None)
    record = {
        "name": s.name if s is not None else None,
        "sha256": s.sha256 if s is not None else None,
        "unit": "body families" if known else "meshes",
        "meshes": meshes,
    }
    if known and known < len(meshes):
        record["unit"] = "body families (meshes of no family: each its own car)"
    return cars, record


def eval_pool_dir() -> Path:
    """Where the evaluation's background pool is looked for: ``$ORBITNET_EVAL_BACKGROUNDS``, or
    ``~/.cache/orbitnet/debian-wallpapers-v1`` (what ``orbitnet data backgrounds`` writes by default)."""
    env = os.environ.get(EVAL_POOL_ENV)
    return Path(env).expanduser() if env else Path.home() / ".cache" / "orbitnet" / EVAL_POOL


def _is_eval_pool(folder: Path) -> bool:
    sources = folder / "SOURCES.md"
    return sources.is_file() and sources.read_text(encoding="utf-8", errors="replace").startswith(SOURCES_MARK)


def open_background_pool(choice: str | os.PathLike | None) -> Optional[BackgroundPool]:
    """The photographs behind the test views: ``"eval"`` (the evaluation's own pool, at
    :func:`eval_pool_dir`), ``"skimage"`` (training's photographs), ``"none"``/``None`` (black),
    or a folder.

    Raises
    ------
    ValueError
        When the evaluation's pool is not where it is looked for: the message says how to get it
        (``orbitnet data backgrounds DIR``) and what else to pass.
    """
    if choice is None or choice == "none":
        return None
    if choice == "skimage":
        return BackgroundPool(None)
    if choice == "eval":
        folder = eval_pool_dir()
        if not _is_eval_pool(folder):
            raise ValueError(
                f"backgrounds: the evaluation's own pool {EVAL_POOL} is not in {folder} "
                f"(from ${EVAL_POOL_ENV} or the default ~/.cache/orbitnet/{EVAL_POOL}): fetch it with "
                f"`orbitnet data backgrounds {folder}` (or into another folder DIR, then set "
                f"{EVAL_POOL_ENV}=DIR), or pass --backgrounds DIR|skimage|none "
                "(skimage: the training photographs, not disjoint from training's)"
            )
        return BackgroundPool(folder)
    return BackgroundPool(choice)


def describe_backgrounds(pool: Optional[BackgroundPool]) -> str:
    """The name a report gives ``pool``: ``debian-wallpapers-v1 (DIR)``, :data:`SKIMAGE_LABEL`,
    ``DIR (a folder of photographs)`` or ``black``."""
    source = getattr(pool, "source", None)
    if pool is None or source is None:
        return "black" if pool is None else type(pool).__name__
    if source == "scikit-image photographs":
        return SKIMAGE_LABEL
    folder = Path(source)
    if _is_eval_pool(folder):
        return f"{EVAL_POOL} ({folder})"
    return f"{folder} (a folder of photographs)"


def model_provenance(path: str | os.PathLike | None) -> Dict[str, Any]:
    """The provenance of a model file or training checkpoint (``None``: the shipped model): its
    path, SHA-256, and the fields of :data:`MODEL_FIELDS` it holds."""
    p = Path(checkpoints.DEFAULT_MODEL) if path is None else checkpoints.checkpoint_path(path)
    record: Dict[str, Any] = {"file": str(p), "sha256": sha256_file(p)}
    state = checkpoints.read_file(p)
    if isinstance(state, dict):
        record.update({k: state[k] for k in MODEL_FIELDS if state.get(k) is not None})
    return record
