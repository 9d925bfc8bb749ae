#!/usr/bin/env python3
"""Generate a ShapeNet-sized car set from the cars at hand, for scale measurements.

ShapeNetCore's 1,350 or so car models have tens of thousands to hundreds of thousands of
triangles each; the cars here (TORCS AC3D bodies, Trigger Rally OBJ bodies) have 150-4,400. This
script makes ``--count`` heavy models from them: each is one of the source cars, refined by
splitting its longest edges until it has a number of triangles drawn from
[``--min-triangles``, ``--max-triangles``], and perturbed (stretched by a few percent along each
axis, its surface displaced along its normals by a smooth random field), so no two models are
the same. Edges are split on welded positions, so the refined surface has no cracks; texture
coordinates and materials are kept per triangle, so textures and material borders stay.

The models are written as ShapeNetCore v2 lays them out (``orbitnet.io.find_meshes`` reads it)::

    OUT/02958343/<32 hex digits>/models/model_normalized.obj   (+y up, front -z, as ShapeNet)
    OUT/02958343/<32 hex digits>/models/model_normalized.mtl
    OUT/02958343/<32 hex digits>/images/texture<i>.png
    OUT/manifest.csv                                           (id, source car, triangles, seed)

The output is a function of ``--seed``, ``--count``, the triangle range and the source files
only; model ``i`` does not depend on ``--count``, so a sample is the start of the full set. The
full set (1,350 models of 50k-200k triangles) takes over 10 GB: keep it outside the repository.

Examples
--------
    python scripts/make_shapenet_scale.py --count 60 --out /work/scratch-shapenet
    python scripts/make_shapenet_scale.py --count 1350 --out /data/shapenet-scale   # > 10 GB
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

REPO = Path(__file__).resolve().parents[1]
DEFAULT_CARS = (Path("/work/cars/train"), REPO.parent / "shared" / "data" / "torcs-cars")
SYNSET = "02958343"  # ShapeNetCore's "car" synset


@dataclass
class Material:
    name: str
    rgb: tuple
    texture: Path | None


@dataclass
class Car:
    """A triangle soup on welded positions, in the canonical frame (front +x, left +y, up +z)."""

    name: str
    positions: np.ndarray  # (P, 3) float64
    tris: np.ndarray  # (F, 3) int64 into positions
    uvs: np.ndarray  # (F, 3, 2) float64, per corner
    mats: np.ndarray  # (F,) int64 into materials
    materials: list


# -- reading -----------------------------------------------------------------------------------


def _weld(positions: np.ndarray, tris: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    unique, inverse = np.unique(np.round(positions, 6), axis=0, return_inverse=True)
    return unique, inverse.reshape(-1)[tris]


def read_ac3d(path: Path) -> Car:
    """A TORCS ``.acc``/``.ac`` body: polygons and triangle strips (SURF type 0 and 4), first uv set.

    AC3D's axes (x front, y up, z right) become canonical ``(x, -z, y)``."""
    lines = path.read_text(errors="replace").splitlines()
    materials, positions, tris, uvs, mats = [], [], [], [], []
    keys: dict = {}
    i, stack = 0, [(np.zeros(3), 1)]  # (translation, kids left) of the open objects
    texture, base, verts = None, 0, []
    while i < len(lines):
        words = lines[i].split()
        i += 1
        if not words:
            continue
        if words[0] == "MATERIAL":
            rgb = tuple(float(x) for x in words[words.index("rgb") + 1 : words.index("rgb") + 4])
            materials.append(rgb)
        elif words[0] == "OBJECT":
            texture, verts = None, []
            loc = stack[-1][0].copy()
            stack.append([loc, 0])
        elif words[0] == "loc":
            stack[-1][0] = stack[-2][0] + np.array([float(x) for x in words[1:4]])
        elif words[0] == "texture" and texture is None:
            texture = path.parent / words[1].strip('"')
        elif words[0] == "numvert":
            n = int(words[1])
            block = np.array([[float(x) for x in lines[i + k].split()[:3]] for k in range(n)]).reshape(-1, 3)
            verts, base = block + stack[-1][0], len(positions)
            positions.extend(verts)
            i += n
        elif words[0] == "SURF":
            kind = int(words[1], 16) & 0xF
            mat = int(lines[i].split()[1])
            n = int(lines[i + 1].split()[1])
            refs = [lines[i + 2 + k].split() for k in range(n)]
            i += 2 + n
            if kind not in (0, 4):
                continue  # lines
            idx = [int(r[0]) for r in refs]
            uv = [(float(r[1]), float(r[2])) for r in refs]
            corners = (
                [(0, k, k + 1) for k in range(1, n - 1)]  # a polygon: a fan
                if kind == 0
                else [(k, k + 1, k + 2) if k % 2 == 0 else (k + 1, k, k + 2) for k in range(n - 2)]
            )
            key = keys.setdefault((mat, texture), len(keys))
            for a, b, c in corners:
                if len({idx[a], idx[b], idx[c]}) == 3:
                    tris.append((base + idx[a], base + idx[b], base + idx[c]))
                    uvs.append((uv[a], uv[b], uv[c]))
                    mats.append(key)
        elif words[0] == "kids":
            stack[-1][1] = int(words[1])
            while len(stack) > 1 and stack[-1][1] == 0:  # close finished objects
                stack.pop()
                if len(stack) > 1:
                    stack[-1][1] -= 1
    p = np.array(positions)[:, [0, 2, 1]] * [1.0, -1.0, 1.0]
    out = [
        Material(f"m{k}", materials[mat] if mat < len(materials) else (0.8, 0.8, 0.8), tex)
        for (mat, tex), k in sorted(keys.items(), key=lambda kv: kv[1])
    ]
    pos, t = _weld(p, np.array(tris))
    return Car(path.stem, pos, t, np.array(uvs, float), np.array(mats), out)


def _read_mtl(path: Path) -> dict:
    out, name = {}, None
    for line in path.read_text(errors="replace").splitlines() if path.is_file() else []:
        words = line.split()
        if words[:1] == ["newmtl"]:
            name = " ".join(words[1:])
            out[name] = Material(name, (0.8, 0.8, 0.8), None)
        elif name and words[:1] == ["Kd"]:
            out[name].rgb = tuple(float(x) for x in words[1:4])
        elif name and words[:1] == ["map_Kd"]:
            out[name].texture = path.parent / words[-1]
    return out


def read_obj(path: Path) -> Car:
    """An OBJ body (ShapeNet axes: +y up, front -z), polygons fanned, with its .mtl."""
    v, vt, tris, uvs, mats, library, keys = [], [], [], [], [], {}, {}
    current = None
    for line in path.read_text(errors="replace").splitlines():
        words = line.split()
        if not words:
            continue
        if words[0] == "v":
            v.append([float(x) for x in words[1:4]])
        elif words[0] == "vt":
            vt.append([float(x) for x in words[1:3]])
        elif words[0] == "mtllib":
            library.update(_read_mtl(path.parent / " ".join(words[1:])))
        elif words[0] == "usemtl":
            current = " ".join(words[1:])
        elif words[0] == "f":
            corners = [w.split("/") for w in words[1:]]
            pi = [int(c[0]) - 1 if int(c[0]) > 0 else len(v) + int(c[0]) for c in corners]
            ti = [int(c[1]) - 1 if len(c) > 1 and c[1] else None for c in corners]
            key = keys.setdefault(current, len(keys))
            for k in range(1, len(corners) - 1):
                tri = (0, k, k + 1)
                tris.append([pi[j] for j in tri])
                uvs.append([vt[ti[j]] if ti[j] is not None else (0.0, 0.0) for j in tri])
                mats.append(key)
    p = np.array(v)
    canonical = np.stack([-p[:, 2], -p[:, 0], p[:, 1]], axis=1)  # front -z, left -x, up +y
    materials = [
        library.get(name) or Material(f"m{k}", (0.8, 0.8, 0.8), None)
        for name, k in sorted(keys.items(), key=lambda kv: kv[1])
    ]
    pos, t = _weld(canonical, np.array(tris))
    return Car(path.stem, pos, t, np.array(uvs, float), np.array(mats), materials)


def source_cars(folders) -> list[Path]:
    """The main body file of every car under ``folders`` (no lower levels of detail), one per name."""
    found: dict[str, Path] = {}
    for folder in folders:
        for p in sorted(Path(folder).rglob("*")):
            if p.suffix.lower() in (".acc", ".ac", ".obj") and "-lod" not in p.stem and p.stem == p.parent.name:
                found.setdefault(p.stem, p)
    return [found[k] for k in sorted(found)]


# -- refining and perturbing -------------------------------------------------------------------


def split_longest_edges(car: Car, target: int) -> Car:
    """Split the longest edges (on welded positions) until the car has at least ``target``
    triangles: a triangle with 1, 2 or 3 split edges becomes 2, 3 or 4, so no crack opens."""
    P, T, UV, M = car.positions, car.tris, car.uvs, car.mats
    while len(T) < target:
        edges = np.sort(np.stack([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]], axis=1), axis=2)  # (F, 3, 2)
        flat = edges.reshape(-1, 2)
        unique, inverse = np.unique(flat, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        length = np.linalg.norm(P[unique[:, 0]] - P[unique[:, 1]], axis=1)
        want = min(len(unique), max(1, (target - len(T)) // 2 + 1))
        chosen = np.zeros(len(unique), bool)
        chosen[np.argsort(-length, kind="stable")[:want]] = True
        mid_index = np.full(len(unique), -1)
        mid_index[chosen] = len(P) + np.arange(int(chosen.sum()))
        P = np.concatenate([P, 0.5 * (P[unique[chosen, 0]] + P[unique[chosen, 1]])])
        mid = mid_index[inverse].reshape(-1, 3)  # midpoint of edge (0-1, 1-2, 2-0) of each face, or -1
        T, UV, M = _split_faces(T, UV, M, mid)
    return Car(car.name, P, T, UV, M, car.materials)


def _split_faces(T, UV, M, mid):
    """Faces with their split edges' midpoints ``mid`` (F, 3) turned into 1-4 faces each."""
    uvm = np.stack([(UV[:, 0] + UV[:, 1]) / 2, (UV[:, 1] + UV[:, 2]) / 2, (UV[:, 2] + UV[:, 0]) / 2], axis=1)
    # Corners 0-2 the face's, 3-5 the midpoints of edges 01, 12, 20.
    idx = np.concatenate([T, mid], axis=1)
    uv6 = np.concatenate([UV, uvm], axis=1)
    split = mid >= 0
    patterns = {  # which edges are split -> the new faces as corner lists
        (0, 0, 0): [(0, 1, 2)],
        (1, 0, 0): [(0, 3, 2), (3, 1, 2)],
        (0, 1, 0): [(0, 1, 4), (0, 4, 2)],
        (0, 0, 1): [(0, 1, 5), (5, 1, 2)],
        (1, 1, 0): [(0, 3, 4), (3, 1, 4), (0, 4, 2)],
        (0, 1, 1): [(0, 1, 4), (0, 4, 5), (5, 4, 2)],
        (1, 0, 1): [(0, 3, 5), (3, 1, 2), (3, 2, 5)],
        (1, 1, 1): [(0, 3, 5), (3, 1, 4), (5, 4, 2), (3, 4, 5)],
    }
    code = split[:, 0] * 4 + split[:, 1] * 2 + split[:, 2]
    order = np.argsort(code, kind="stable")  # faces grouped by pattern, in a fixed order
    out_t, out_uv, out_m = [], [], []
    for pattern, faces in patterns.items():
        rows = order[code[order] == pattern[0] * 4 + pattern[1] * 2 + pattern[2]]
        for corners in faces:
            c = list(corners)
            out_t.append(idx[rows][:, c])
            out_uv.append(uv6[rows][:, c])
            out_m.append(M[rows])
    return np.concatenate(out_t), np.concatenate(out_uv), np.concatenate(out_m)


def perturb(car: Car, rng: np.random.Generator, stretch: float = 0.06, relief: float = 0.004) -> Car:
    """Stretch each axis by up to +-``stretch`` and displace the surface along its normals by a
    smooth random field of amplitude ``relief`` of the car's size (six plane waves)."""
    P = car.positions * (1.0 + rng.uniform(-stretch, stretch, size=3))
    corners = P[car.tris]
    face_n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])  # area-weighted
    normals = np.zeros_like(P)
    for k in range(3):
        np.add.at(normals, car.tris[:, k], face_n)
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    size = float(np.linalg.norm(P.max(axis=0) - P.min(axis=0)))
    waves = rng.normal(size=(6, 3)) * (2 * np.pi * rng.uniform(2.0, 12.0, size=(6, 1))) / size
    phase = rng.uniform(0, 2 * np.pi, size=6)
    field = np.sin(P @ waves.T + phase).sum(axis=1) / np.sqrt(6)
    return Car(car.name, P + normals * (relief * size * field)[:, None], car.tris, car.uvs, car.mats, car.materials)


# -- writing -----------------------------------------------------------------------------------


def _texture_png(src: Path, dest: Path) -> bool:
    try:
        with Image.open(src) as im:
            im.convert("RGBA" if "A" in im.getbands() else "RGB").save(dest, optimize=False)
        return True
    except (OSError, ValueError) as e:
        print(f"warning: {src}: texture not converted ({e}); material colour only", file=sys.stderr)
        return False


def write_model(car: Car, folder: Path) -> int:
    """``folder/models/model_normalized.{obj,mtl}`` and ``folder/images/``; the number of triangles."""
    models, images = folder / "models", folder / "images"
    models.mkdir(parents=True, exist_ok=True)
    textures: dict[Path, str] = {}
    mtl = []
    for k, m in enumerate(car.materials):
        mtl += [f"newmtl material_{k}", "Kd {:.4f} {:.4f} {:.4f}".format(*m.rgb), "Ka 0 0 0", "Ks 0 0 0", "d 1"]
        if m.texture is not None and m.texture.is_file():
            if m.texture not in textures:
                images.mkdir(exist_ok=True)
                name = f"texture{len(textures)}.png"
                textures[m.texture] = name if _texture_png(m.texture, images / name) else ""
            if textures[m.texture]:
                mtl.append(f"map_Kd ../images/{textures[m.texture]}")
        mtl.append("")
    (models / "model_normalized.mtl").write_text("\n".join(mtl))
    p = car.positions
    shapenet = np.stack([-p[:, 1], p[:, 2], -p[:, 0]], axis=1)  # canonical -> +y up, front -z
    uv_unique, uv_index = np.unique(np.round(car.uvs.reshape(-1, 2), 5), axis=0, return_inverse=True)
    uv_index = uv_index.reshape(-1, 3) + 1
    with open(models / "model_normalized.obj", "w") as f:
        f.write("# generated by orbitnet scripts/make_shapenet_scale.py\nmtllib model_normalized.mtl\n")
        np.savetxt(f, shapenet, fmt="v %.6f %.6f %.6f")
        np.savetxt(f, uv_unique, fmt="vt %.5f %.5f")
        order = np.argsort(car.mats, kind="stable")
        t, u, mats = car.tris[order] + 1, uv_index[order], car.mats[order]
        starts = np.flatnonzero(np.r_[True, mats[1:] != mats[:-1]])
        for a, b in zip(starts, list(starts[1:]) + [len(mats)]):
            f.write(f"usemtl material_{mats[a]}\n")
            rows = np.stack([t[a:b, 0], u[a:b, 0], t[a:b, 1], u[a:b, 1], t[a:b, 2], u[a:b, 2]], axis=1)
            np.savetxt(f, rows, fmt="f %d/%d %d/%d %d/%d")
    return len(car.tris)


def model_id(seed: int, index: int) -> str:
    """A ShapeNet-like 32-hex-digit id, a function of the seed and the model's index."""
    return hashlib.md5(f"orbitnet-shapenet-scale {seed} {index}".encode()).hexdigest()


def make_model(sources: list[Path], cache: dict, seed: int, index: int, low: int, high: int, out: Path) -> dict:
    rng = np.random.default_rng([seed, index])
    src = sources[int(rng.integers(len(sources)))]
    if src not in cache:
        cache[src] = read_obj(src) if src.suffix.lower() == ".obj" else read_ac3d(src)
    target = int(rng.integers(low, high + 1))
    car = perturb(split_longest_edges(cache[src], target), rng)
    ident = model_id(seed, index)
    triangles = write_model(car, out / SYNSET / ident)
    return {"id": ident, "source": src.stem, "triangles": triangles, "seed": seed, "index": index}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True, help="output folder (outside the repository)")
    p.add_argument("--count", type=int, default=1350, help="models to write (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--min-triangles", type=int, default=50_000)
    p.add_argument("--max-triangles", type=int, default=200_000)
    p.add_argument("--cars", type=Path, action="append", help="folders of source cars (repeatable)")
    p.add_argument("--start", type=int, default=0, help="first model index (to add to a set)")
    args = p.parse_args(argv)
    if args.count < 1 or not 1 <= args.min_triangles <= args.max_triangles:
        p.error("--count must be >= 1 and 1 <= --min-triangles <= --max-triangles")
    out = args.out.resolve()
    if out == REPO or REPO in out.parents:
        p.error(f"--out {out} is inside the repository: the set is large, keep it outside")
    sources = source_cars(args.cars or [d for d in DEFAULT_CARS if d.is_dir()])
    if not sources:
        p.error("no source cars found (give --cars DIR with TORCS .acc or OBJ car folders)")
    out.mkdir(parents=True, exist_ok=True)
    cache: dict = {}
    manifest = out / "manifest.csv"
    new = not manifest.exists() or args.start == 0
    with open(manifest, "w" if new else "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["id", "source", "triangles", "seed", "index"])
        if new:
            writer.writeheader()
        for i in range(args.start, args.start + args.count):
            row = make_model(sources, cache, args.seed, i, args.min_triangles, args.max_triangles, out)
            writer.writerow(row)
            f.flush()
            print(
                f"[{i + 1 - args.start}/{args.count}] {row['id']} {row['source']} {row['triangles']} triangles",
                flush=True,
            )
    print(f"wrote {args.count} models from {len(sources)} source cars under {out / SYNSET}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
