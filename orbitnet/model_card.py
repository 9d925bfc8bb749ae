"""What a model was trained on, and its model card (issue 14, item 6).

:func:`training_provenance` gathers, from a run's training configuration, what a model's figures
rest on: every real mesh file it trained on (path, SHA-256, body family and split from the split
file, the licence of the source it came from), the procedural family, the split file's hash, the
background photographs (count and one digest of their hashes), the initial model of a fine-tune,
and the code (orbitnet version, git commit where the package runs from a checkout).
``orbitnet export`` stores it in the model file under ``provenance``; ``orbitnet eval`` copies it
into every report; :func:`model_card` writes it out as Markdown (``orbitnet card MODEL.pt``).

The mesh files are hashed when the model is exported, from the folders its configuration names,
and the record says so (``recorded``): a folder that has changed since training shows up as a
different hash, a folder that is gone as ``missing``.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import os
import subprocess
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional

from ._version import __version__
from .constants import DEFAULT_PROCEDURAL_CARS, IMAGE_SUFFIXES
from .io import find_meshes, sha256_file
from .splits import DEFAULT_SPLIT, load_split

__all__ = ["training_provenance", "model_card", "git_commit"]


def git_commit(path: str | os.PathLike | None = None) -> Optional[Dict[str, Any]]:
    """``{"commit", "dirty"}`` of the git checkout holding ``path`` (default: this package), or
    None where it is not in one (an installed wheel) or git is missing."""
    where = Path(path) if path is not None else Path(__file__).parent
    try:
        head = subprocess.run(
            ["git", "-C", str(where), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10
        )
        if head.returncode != 0:
            return None
        status = subprocess.run(
            ["git", "-C", str(where), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": head.stdout.strip(), "dirty": bool(status.stdout.strip())}


def _licence_of_source(source: str) -> Optional[str]:
    from .sources import SOURCES  # the fetchers' registry: imported only when meshes are named

    entry = SOURCES.get(source)
    return entry.licence if entry is not None else None


def _mesh_records(folder: Path, split) -> List[Dict[str, Any]]:
    records = []
    for path in find_meshes(folder):
        family = split.family_of_path(path, strict=False) if split is not None else None
        source = family.name.split("/", 1)[0] if family is not None else None
        records.append(
            {
                "path": path.relative_to(folder).as_posix(),
                "sha256": sha256_file(path),
                "family": family.name if family is not None else None,
                "split": family.split if family is not None else None,
                "licence": _licence_of_source(source) if source is not None else None,
            }
        )
    return records


def _meshes(folder: Optional[str], split) -> Optional[Dict[str, Any]]:
    if not folder:
        return None
    root = Path(folder)
    if not root.is_dir():
        return {"folder": folder, "missing": True, "files": []}
    files = _mesh_records(root, split)
    families = sorted({f["family"] for f in files if f["family"] is not None})
    licences = sorted({f["licence"] for f in files if f["licence"] is not None})
    return {"folder": folder, "missing": False, "files": files, "families": families, "licences": licences}


def _backgrounds(folder: Optional[str]) -> Dict[str, Any]:
    if not folder:
        return {"pool": "scikit-image photographs (the default of training)", "folder": None}
    root = Path(folder)
    if not root.is_dir():
        return {"pool": None, "folder": folder, "missing": True}
    photos = sorted(p for p in root.rglob("*") if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
    digest = hashlib.sha256()
    for p in photos:
        digest.update(f"{p.relative_to(root).as_posix()} {sha256_file(p)}\n".encode())
    sources = root / "SOURCES.md"
    title = sources.read_text(errors="replace").splitlines()[0].lstrip("# ").strip() if sources.is_file() else None
    return {"pool": title, "folder": folder, "missing": False, "photos": len(photos), "sha256": digest.hexdigest()}


def training_provenance(train_config: Mapping[str, Any], init: Optional[Mapping[str, Any]] = None) -> Dict[str, Any]:
    """The provenance record of a model trained with ``train_config`` (a run's saved configuration).

    Parameters
    ----------
    train_config : mapping
        ``TrainConfig`` as a checkpoint stores it (``meshes``, ``procedural``, ``backgrounds``,
        ``split``, ...); fields that older runs lack take the values those runs had.
    init : mapping, optional
        The initial model of a fine-tuned run, as the checkpoint records it (path, sha256, step).

    Returns
    -------
    dict
        ``meshes`` (folder, files with sha256 / family / split / licence, families, licences; None
        without ``--meshes``), ``procedural`` (count, version), ``split`` (name, sha256),
        ``backgrounds``, ``init``, ``code`` (the exporting orbitnet's version and git commit) and
        ``recorded``.
    """
    split_name = train_config.get("split", DEFAULT_SPLIT)
    split = load_split(split_name) if split_name not in (None, "none") else None
    with_meshes = bool(train_config.get("meshes"))
    procedural = train_config.get("procedural")
    if train_config.get("dataset"):
        procedural = 0  # a static render_orbits folder: no live procedural cars
    elif procedural is None:
        procedural = 0 if with_meshes else DEFAULT_PROCEDURAL_CARS
    return {
        "meshes": _meshes(train_config.get("meshes"), split),
        "procedural": {"count": int(procedural), "version": int(train_config.get("procedural_version", 1))},
        "split": {"name": split.name, "sha256": split.sha256} if split is not None else None,
        "backgrounds": _backgrounds(train_config.get("backgrounds")),
        "init": dict(init) if init else None,
        "code": {"orbitnet_version": __version__, "git": git_commit()},
        "recorded": f"at export, {_dt.datetime.now(_dt.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}",
    }


def _card_meshes(meshes: Optional[Mapping[str, Any]]) -> List[str]:
    if meshes is None:
        return ["No mesh files: procedural cars only."]
    if meshes.get("missing"):
        return [f"`{meshes['folder']}`: the folder was gone when the model was exported (not hashed)."]
    lines = [
        f"{len(meshes['files'])} files from `{meshes['folder']}`, "
        f"{len(meshes['families'])} body families; licences: {'; '.join(meshes['licences']) or 'unknown'}.",
        "",
        "| file | family | split | licence | SHA-256 |",
        "|---|---|---|---|---|",
    ]
    for f in meshes["files"]:
        lines.append(
            f"| {f['path']} | {f['family'] or '-'} | {f['split'] or '-'} | {f['licence'] or 'unknown'} "
            f"| `{f['sha256'][:16]}` |"
        )
    return lines


def _card_data(p: Mapping[str, Any], cfg: Mapping[str, Any]) -> List[str]:
    bg = p.get("backgrounds") or {}
    split = p.get("split") or {}
    proc = p.get("procedural") or {}
    init = p.get("init")
    lines = [
        f"- Procedural cars: {proc.get('count', 0)} of version {proc.get('version', 1)} (generated on demand).",
        f"- Split file: {split.get('name', 'none')} (sha256 `{split.get('sha256', '-')}`); "
        "no mesh of its val or test families was trained on.",
        f"- Backgrounds: {bg.get('pool') or 'unknown'}"
        + (
            f", {bg['photos']} photographs from `{bg['folder']}` (digest `{bg['sha256'][:16]}`)"
            if bg.get("photos")
            else ""
        )
        + ".",
        f"- Augmentation: `{cfg.get('augment') or 'none'}`; shape jitter {cfg.get('shape_jitter', 0)}; "
        f"anti-aliasing {cfg.get('antialias', 'ssaa2')}; triangle budget {cfg.get('max_triangles', 0)}.",
    ]
    if init:
        lines.append(
            f"- Fine-tuned from `{init.get('path')}` (sha256 `{str(init.get('sha256'))[:16]}`, step {init.get('step')})."
        )
    return lines


def _card_calibration(cal: Optional[Mapping[str, Any]]) -> List[str]:
    if not cal:
        return ["## Confidence", "", "Not calibrated: confidences are unavailable (`orbitnet calibrate`).", ""]
    split = cal.get("split") or {}
    return [
        "## Confidence",
        "",
        f"Calibrated on {len(cal.get('meshes', []))} meshes of the val families of {split.get('name')} "
        f"({', '.join(cal.get('families', []))}), {cal.get('views')} views at {len(cal.get('elevations', []))} "
        f"elevations over {cal.get('backgrounds')}, {cal.get('date')}: confidence is P(error <= "
        f"{(cal.get('thresholds') or {}).get('accurate_deg', 15):g}°), P(flip) is P(error > "
        f"{(cal.get('thresholds') or {}).get('flip_deg', 165):g}°).",
        "",
    ]


def model_card(state: Mapping[str, Any], name: str = "model") -> str:
    """A model card in Markdown for a model file's contents (``orbitnet card``).

    ``state`` is what :func:`orbitnet.checkpoints.read_file` returns for a model file. Models
    exported before provenance was recorded get a card that says so.
    """
    cfg = state.get("train_config") or {}
    mcfg = state.get("model_config") or {}
    p = state.get("provenance")
    lines = [
        f"# Model card: {name}",
        "",
        f"OrbitNet (K = {mcfg.get('K', 36)} views, convolution widths {mcfg.get('conv_widths')}, "
        f"decoding {mcfg.get('decode_views')} views a step), trained {state.get('step')} steps "
        f"({(state.get('elapsed_s') or 0) / 3600:.1f} h); format {state.get('format')}, orbitnet "
        f"{state.get('orbitnet_version')}.",
        "",
    ]
    if state.get("note"):
        lines += ["## How it was trained", "", str(state["note"]), ""]
    if p is None:
        lines += ["This model file was exported before provenance was recorded: its training meshes are not listed."]
        return "\n".join(lines) + "\n"
    git = (p.get("code") or {}).get("git") or {}
    lines += _card_calibration(state.get("calibration"))
    lines += ["## Training data", ""] + _card_data(p, cfg) + ["", "### Real meshes", ""] + _card_meshes(p.get("meshes"))
    lines += [
        "",
        "## Code",
        "",
        f"Exported by orbitnet {p['code']['orbitnet_version']}, commit `{git.get('commit', 'unknown')}`"
        + (" (with local changes)" if git.get("dirty") else "")
        + f"; provenance recorded {p.get('recorded')}. The training code's commit, where it differs, is in"
        " the note above.",
    ]
    return "\n".join(lines) + "\n"
