#!/usr/bin/env python
"""Rendering throughput: orbitnet's batched renderer against pyrender, in one process.

Prints views/s at 64x64, K=36 azimuths, batch 16, elevation 20 degrees, for a TORCS car
(``--mesh``, default car1-trb1) and for ``orbitnet.meshes.procedural_car(0)``, measured as

* ``orbitnet batched``: one ``render_orbits`` call for 16 x 36 views, with the default anti-aliasing
  (``supersample=2``: drawn at 128x128, box-filtered down) and without (``supersample=1``);
* ``orbitnet per view``: one ``render_orbits`` call per view (576 calls a repetition);
* ``pyrender``: ``pyrender.OffscreenRenderer`` on the same triangles, same camera (perspective, yfov
  40 degrees, aspect 1, distance 3 from a mesh normalised to a unit bounding sphere about its
  bounding-box centre), ambient + one directional light, the same 576 views one ``render`` call each
  (pyrender has no batching). pyrender 0.1.45 always draws into a 4x multisampled framebuffer (there
  is no option to turn it off), so its default row is 4x MSAA; a second row patches the sample count
  to 0 (no anti-aliasing) for the like-for-like comparison with ``supersample=1``. pyrender culls
  back faces by default and orbitnet does not by default, so pyrender is also measured with
  ``SKIP_CULL_FACES`` and orbitnet batched also with ``cull_backfaces=True``.
  A silhouette check (no AA, no culling) confirms both renderers draw the same pixels.

Each figure is ``repetitions x 576 views`` divided by the total time of those repetitions, after
one warm-up repetition; the spread (fastest and slowest repetition) and the cores this process kept
busy are printed beside it. The machine's other CPU use during each measurement is read from
/proc/stat: rows disturbed by another process are flagged, and the run says so at the end.

Usage::

    .venv/bin/python benchmarks/render_bench.py [--mesh PATH.acc] [--quick] [--json OUT.json]

``--bare-gl`` instead measures orbitnet batched against a bare-GL baseline (``bare_gl.py``: one
tiled atlas, one instanced draw, one ``glReadPixels``, flat shading, orbitnet's camera) on the
issue's three meshes, the two interleaved in this process (``bare_gl_bench.py``); ``--glprobe EXE``
checks the baseline against the team's probe, ``--msaa`` adds msaa4 against ssaa2::

    .venv/bin/python benchmarks/render_bench.py --bare-gl [--rounds 6] [--quick] [--msaa] [--glprobe EXE]
"""

from __future__ import annotations

import argparse
import inspect
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

# pyrender picks its GL platform at import time from PYOPENGL_PLATFORM; set it before anything
# imports OpenGL. EGL first; if pyrender fails on EGL the run re-executes itself with osmesa (main()).
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from orbitnet import meshes  # noqa: E402
from orbitnet.render import Renderer  # noqa: E402

# The TORCS cars lie in ../shared beside the repository (see ../shared/DESIGN.md).
DEFAULT_MESH = str(
    Path(__file__).resolve().parents[2] / "shared" / "data" / "torcs-cars" / "car1-trb1" / "car1-trb1.acc"
)
SIZE, K, BATCH, ELEVATION = 64, 36, 16, 20.0
DISTANCE, FOV = 3.0, 40.0
VIEWS = BATCH * K  # 576 views a repetition, for every method


# --------------------------------------------------------------------------------------------
# A minimal AC3D (.ac / TORCS .acc) reader, for the pyrender baseline's geometry only.
# Vertices (3 floats, or 6 with the normals TORCS's .acc adds), polygon surfaces (fan-triangulated),
# triangle strips (TORCS SURF type 4), lines skipped, per-object `rot`/`loc` composed down the
# `kids` hierarchy, one flat colour per material. Textures are ignored: this is a speed baseline,
# and leaving pyrender untextured only makes its fragment shader cheaper.
# --------------------------------------------------------------------------------------------
def read_ac3d(path: str):
    lines = Path(path).read_text(errors="replace").splitlines()
    if not lines or not lines[0].startswith("AC3D"):
        raise ValueError(f"{path}: not an AC3D file")
    materials: list[tuple[float, float, float]] = []
    positions: list[np.ndarray] = []  # per object, world coordinates
    normals: list[np.ndarray | None] = []
    tris: list[tuple[int, int, int, int]] = []  # (a, b, c, material), global vertex indices
    base = 0
    i = 1

    def parse_object(parent_rot: np.ndarray, parent_loc: np.ndarray) -> None:
        nonlocal i, base
        rot, loc = np.eye(3), np.zeros(3)
        verts = np.zeros((0, 3))
        vnorm = None
        obj_base = None
        while i < len(lines):
            tok = lines[i].split()
            i += 1
            if not tok:
                continue
            key = tok[0]
            if key == "rot":
                rot = np.array([float(x) for x in tok[1:10]]).reshape(3, 3)
            elif key == "loc":
                loc = np.array([float(x) for x in tok[1:4]])
            elif key == "data":
                n = int(tok[1])
                consumed = 0
                while consumed < n and i < len(lines):  # the data block may span lines
                    consumed += len(lines[i]) + 1
                    i += 1
            elif key == "numvert":
                n = int(tok[1])
                rows = [lines[i + j].split() for j in range(n)]
                i += n
                verts = np.array([[float(x) for x in r[:3]] for r in rows]).reshape(-1, 3)
                if n and all(len(r) >= 6 for r in rows):
                    vnorm = np.array([[float(x) for x in r[3:6]] for r in rows])
            elif key == "numsurf":
                # AC3D: world = parent_rot @ (rot @ v + loc) + parent_loc  (rot is row-major)
                world_rot = parent_rot @ rot
                world_loc = parent_rot @ loc + parent_loc
                obj_base = base
                positions.append(verts @ world_rot.T + world_loc)
                normals.append(None if vnorm is None else vnorm @ world_rot.T)
                base += len(verts)
                for _ in range(int(tok[1])):
                    flags = mat = None
                    refs: list[int] = []
                    while i < len(lines):
                        t = lines[i].split()
                        i += 1
                        if not t:
                            continue
                        if t[0] == "SURF":
                            flags = int(t[1], 0)
                        elif t[0] == "mat":
                            mat = int(t[1])
                        elif t[0] == "refs":
                            n = int(t[1])
                            refs = [int(lines[i + j].split()[0]) for j in range(n)]
                            i += n
                            break
                    kind = (flags or 0) & 0xF
                    mat = mat or 0
                    if kind == 0:  # polygon: fan
                        for j in range(1, len(refs) - 1):
                            tris.append((refs[0] + obj_base, refs[j] + obj_base, refs[j + 1] + obj_base, mat))
                    elif kind == 4:  # triangle strip, alternating winding
                        for j in range(len(refs) - 2):
                            a, b, c = refs[j], refs[j + 1], refs[j + 2]
                            if j % 2:
                                a, b = b, a
                            tris.append((a + obj_base, b + obj_base, c + obj_base, mat))
                    # 1, 2: closed / open lines, not drawn
            elif key == "kids":
                n = int(tok[1])
                world_rot = parent_rot @ rot
                world_loc = parent_rot @ loc + parent_loc
                for _ in range(n):
                    # Skip to the child's OBJECT line.
                    while i < len(lines) and not lines[i].startswith("OBJECT"):
                        i += 1
                    i += 1
                    parse_object(world_rot, world_loc)
                return

    while i < len(lines):
        tok = lines[i].split()
        i += 1
        if tok and tok[0] == "MATERIAL":
            k = tok.index("rgb")
            materials.append(tuple(float(x) for x in tok[k + 1 : k + 4]))
        elif tok and tok[0] == "OBJECT":
            parse_object(np.eye(3), np.zeros(3))
    v = np.concatenate(positions) if positions else np.zeros((0, 3))
    if all(n is not None for n in normals) and normals:
        nrm = np.concatenate(normals)
    else:
        nrm = None
    t = np.array(tris, dtype=np.int64).reshape(-1, 4)
    return v.astype(np.float32), t[:, :3], t[:, 3], nrm, materials


def drop_degenerate(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Mask of triangles with distinct corner positions and non-zero area (as the C++ importer)."""
    a, b, c = (v[f[:, k]].astype(np.float64) for k in range(3))
    area2 = np.square(np.cross(b - a, c - a)).sum(1)
    same = (a == b).all(1) | (b == c).all(1) | (a == c).all(1)
    return (area2 > 0) & ~same


def normalise(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Centre on the bounding-box centre of the referenced vertices, scale to a unit bounding sphere."""
    used = v[np.unique(f)]
    centre = (used.min(0) + used.max(0)) / 2
    radius = np.linalg.norm(used - centre, axis=1).max()
    return ((v - centre) / radius).astype(np.float32)


def smooth_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    out = np.zeros_like(v)
    for k in range(3):
        np.add.at(out, f[:, k], n)
    length = np.linalg.norm(out, axis=1, keepdims=True)
    return (out / np.where(length > 0, length, 1)).astype(np.float32)


class BaselineMesh:
    """Triangles for pyrender: groups of (positions, normals, faces, rgba) in the canonical frame."""

    def __init__(self, name: str, groups, note: str):
        self.name, self.groups, self.note = name, groups, note
        self.triangles = sum(len(g[2]) for g in groups)


def baseline_from_ac3d(path: str) -> BaselineMesh:
    v, f, mat, nrm, materials = read_ac3d(path)
    keep = drop_degenerate(v, f)
    f, mat = f[keep], mat[keep]
    # AC3D (TORCS): +y up, +x front -> canonical z up, +x front, +y left: (x, y, z) -> (x, -z, y).
    axes = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], dtype=np.float32)
    v = v @ axes.T
    nrm = smooth_normals(v, f) if nrm is None else (nrm @ axes.T).astype(np.float32)
    v = normalise(v, f)
    groups = []
    for m in np.unique(mat):
        fm = f[mat == m]
        used, inverse = np.unique(fm, return_inverse=True)
        rgb = materials[m] if m < len(materials) else (0.8, 0.8, 0.8)
        groups.append(
            (v[used], nrm[used], inverse.reshape(-1, 3).astype(np.uint32), np.array(list(rgb) + [1.0], np.float32))
        )
    return BaselineMesh(
        Path(path).name, groups, f"{len(groups)} flat material colour(s), texture not bound (speed baseline)"
    )


def baseline_from_arrays(name: str, vertices, faces, colors) -> BaselineMesh:
    v = np.asarray(vertices, np.float32)
    f = np.asarray(faces, np.int64)
    f = f[drop_degenerate(v, f)]
    v = normalise(v, f)
    rgba = np.asarray(colors, np.float32) / 255.0
    return BaselineMesh(name, [(v, smooth_normals(v, f), f.astype(np.uint32), rgba)], "per-vertex colours")


# --------------------------------------------------------------------------------------------
# Timing
# --------------------------------------------------------------------------------------------
def _busy_seconds() -> float | None:
    """CPU-seconds all processes of the machine have been busy (from /proc/stat), or None."""
    try:
        with open("/proc/stat") as fh:
            f = [int(x) for x in fh.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    busy = f[0] + f[1] + f[2] + sum(f[5:8])  # user nice system irq softirq steal
    return busy / os.sysconf("SC_CLK_TCK")


def _own_seconds() -> float:
    t = os.times()
    return t.user + t.system  # this process, all threads (llvmpipe's included)


def measure(fn, reps: int) -> dict:
    """Views/s of `fn` (which renders VIEWS views) over `reps` repetitions after one warm-up.

    Also records how busy *other* processes kept the machine meanwhile (``other_load``, in cores):
    on a shared 2-core machine a concurrent build or test run halves these figures.
    """
    fn()
    times = []
    busy0, own0 = _busy_seconds(), _own_seconds()
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    busy1, own1 = _busy_seconds(), _own_seconds()
    total = sum(times)
    other = None if busy0 is None else max(0.0, (busy1 - busy0) - (own1 - own0)) / total
    return {
        "views_per_s": reps * VIEWS / total,
        "reps": reps,
        "views": reps * VIEWS,
        "seconds": total,
        "fastest_views_per_s": VIEWS / min(times),
        "slowest_views_per_s": VIEWS / max(times),
        "own_cpu_cores": (own1 - own0) / total,
        "other_load": other,
    }


def look_at_pose(elevation_deg: float, distance: float) -> np.ndarray:
    """Camera-to-world matrix of a pyrender camera (looks down its -z, +y up) on the +x side."""
    e = math.radians(elevation_deg)
    eye = np.array([distance * math.cos(e), 0.0, distance * math.sin(e)])
    back = eye / np.linalg.norm(eye)  # camera +z points away from the target
    right = np.cross(-back, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(back, right)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = right, up, back, eye
    return pose


def rot_z(deg: float) -> np.ndarray:
    a = math.radians(deg)
    m = np.eye(4)
    m[:2, :2] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
    return m


class PyrenderBench:
    def __init__(self):
        # pyrender 0.1.45 uses np.infty, removed in numpy 2: restore the alias before importing it.
        self.patched_infty = not hasattr(np, "infty")
        if self.patched_infty:
            np.infty = np.inf
        import pyrender
        from OpenGL import GL

        self.pyrender, self.GL = pyrender, GL
        self.platform = os.environ.get("PYOPENGL_PLATFORM")
        self._renderers: dict = {}

    def scene(self, mesh: BaselineMesh):
        pr = self.pyrender
        prims = []
        for v, n, f, rgba in mesh.groups:
            if rgba.ndim == 1:
                mat = pr.MetallicRoughnessMaterial(baseColorFactor=rgba, metallicFactor=0.0, roughnessFactor=0.8)
                prims.append(pr.Primitive(positions=v, normals=n, indices=f, material=mat))
            else:
                mat = pr.MetallicRoughnessMaterial(metallicFactor=0.0, roughnessFactor=0.8)
                prims.append(pr.Primitive(positions=v, normals=n, indices=f, color_0=rgba, material=mat))
        scene = pr.Scene(bg_color=[0.0, 0.0, 0.0, 0.0], ambient_light=[0.35, 0.35, 0.35])
        node = scene.add(pr.Mesh(primitives=prims))
        cam = pr.PerspectiveCamera(yfov=math.radians(FOV), aspectRatio=1.0, znear=0.5, zfar=10.0)
        scene.add(cam, pose=look_at_pose(ELEVATION, DISTANCE))
        # Directional light from azimuth 30, elevation 50 (the orbitnet default), fixed in the world.
        scene.add(pr.DirectionalLight(color=np.ones(3), intensity=2.0), pose=_light_pose(30.0, 50.0))
        return scene, node

    def renderer(self, msaa: bool):
        """The OffscreenRenderer for msaa (created once, kept alive until the process exits).

        msaa=False patches pyrender's hard-coded 4 samples to 0. The renderers are never deleted:
        pyrender's EGL ``delete_context`` (also run from ``__del__``) calls ``eglTerminate`` on the
        display, and EGL hands every client of the same device the *same* display, so deleting a
        pyrender renderer would terminate orbitnet's display too (its next call then fails with
        EGL_BAD_DISPLAY).
        """
        if msaa not in self._renderers:
            r = self.pyrender.OffscreenRenderer(SIZE, SIZE)
            r._orbit_msaa = msaa
            self._renderers[msaa] = r
        return self._renderers[msaa]

    def render(self, r, scene, flags=0):
        import pyrender.renderer as prr

        if r._orbit_msaa:
            return r.render(scene, flags=flags)
        original = prr.glRenderbufferStorageMultisample
        prr.glRenderbufferStorageMultisample = lambda target, samples, fmt, w, h: original(target, 0, fmt, w, h)
        try:
            return r.render(scene, flags=flags)
        finally:
            prr.glRenderbufferStorageMultisample = original

    def info(self, r) -> dict:
        GL = self.GL
        r._platform.make_current()
        try:
            out = {
                "platform": self.platform,
                "gl_renderer": GL.glGetString(GL.GL_RENDERER).decode(),
                "gl_version": GL.glGetString(GL.GL_VERSION).decode(),
            }
            ms = getattr(r._renderer, "_main_cb_ms", None)
            if ms is not None:
                GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, ms)
                out["samples"] = int(GL.glGetRenderbufferParameteriv(GL.GL_RENDERBUFFER, GL.GL_RENDERBUFFER_SAMPLES))
        finally:
            r._platform.make_uncurrent()
        return out


def _light_pose(azimuth: float, elevation: float) -> np.ndarray:
    """Pose of a pyrender DirectionalLight (shines down its -z) whose light comes *from* (az, el)."""
    a, e = math.radians(azimuth), math.radians(elevation)
    towards_light = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
    z = towards_light
    x = np.cross([0.0, 0.0, 1.0], z)
    x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-9 else np.array([1.0, 0.0, 0.0])
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2] = x, y, z
    return pose


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    union = (a | b).sum()
    return float((a & b).sum() / union) if union else 1.0


# --------------------------------------------------------------------------------------------
AA_TEXT = {
    "ss2": "supersample 2 (4 spp, default)",
    "ss1": "none (supersample 1)",
    "msaa4": "4x MSAA (pyrender default, fixed)",
    "none": "none (patched to 0 samples)",
}


def bench_mesh(label: str, load_ours, baseline: BaselineMesh, renderers: dict, pyb, reps: dict, results: list):
    azimuths = np.arange(K) * (360.0 / K)
    entry = {"mesh": label, "rows": []}
    refs = {ss: load_ours(r) for ss, r in renderers.items()}
    tri = {ss: ref.triangles for ss, ref in refs.items()}
    entry["triangles_orbitnet"] = tri[2]
    entry["triangles_pyrender"] = baseline.triangles
    entry["pyrender_geometry"] = baseline.note
    print(
        f"\n== {label}: orbitnet draws {tri[2]} triangles, pyrender {baseline.triangles} ({baseline.note})", flush=True
    )
    if tri[2] != baseline.triangles:
        print(f"   ** triangle counts differ by {tri[2] - baseline.triangles} **")

    def row(method, aa, cull, stats):
        stats = dict(method=method, aa=aa, anti_aliasing=AA_TEXT[aa], cull=cull, **stats)
        entry["rows"].append(stats)
        other = stats.get("other_load")
        warn = f"  ** other processes busy {other:.1f} cores **" if other is not None and other > 0.1 else ""
        label_ = f"{method}, {AA_TEXT[aa]}" + (", back-face culling" if cull else "")
        print(
            f"   {label_:<72} {stats['views_per_s']:6.0f} views/s "
            f"(reps {stats['fastest_views_per_s']:.0f}..{stats['slowest_views_per_s']:.0f}, {stats['reps']} x {VIEWS}, "
            f"{stats['own_cpu_cores']:.1f} cores){warn}",
            flush=True,
        )
        return stats

    out = np.empty((BATCH, 1, K, SIZE, SIZE, 4), np.uint8)
    for cull in (False, True):  # culling: like pyrender's default, valid for closed meshes only
        for ss in (2, 1):
            r, m = renderers[ss], refs[ss]
            row(
                "orbitnet batched",
                f"ss{ss}",
                cull,
                measure(
                    lambda: r.render_orbits(
                        [m] * BATCH, azimuths=K, elevations=[ELEVATION], out=out, cull_backfaces=cull
                    ),
                    reps["batched"],
                ),
            )
    for ss in (2, 1):
        r, m = renderers[ss], refs[ss]
        one = np.empty((1, 1, 1, SIZE, SIZE, 4), np.uint8)

        def per_view():
            for _ in range(BATCH):
                for az in azimuths:
                    r.render_orbits([m], azimuths=[az], elevations=[ELEVATION], start_azimuths=[0.0], out=one)

        row("orbitnet per view", f"ss{ss}", False, measure(per_view, reps["per_view"]))

    if pyb is not None:
        poses = [rot_z(az) for az in azimuths]
        # pyrender's default culls back faces; orbitnet's default draws both sides (TORCS winding is
        # not trusted), so the no-culling rows are the like-for-like amount of raster work.
        for cull in (True, False):
            flags = pyb.pyrender.RenderFlags.NONE if cull else pyb.pyrender.RenderFlags.SKIP_CULL_FACES
            for msaa in (True, False):
                pr = pyb.renderer(msaa)
                scene, node = pyb.scene(baseline)  # pyrender binds a mesh to one renderer's context

                def per_view_pr():
                    for _ in range(BATCH):
                        for pose in poses:
                            scene.set_pose(node, pose)
                            pyb.render(pr, scene, flags)

                stats = measure(per_view_pr, reps["pyrender"])
                info = pyb.info(pr)
                stats["samples"] = info.get("samples")
                entry.setdefault("pyrender_info", info)
                row("pyrender per view", "msaa4" if msaa else "none", cull, stats)
                if not msaa and not cull:
                    # Same geometry, camera and pose: without anti-aliasing or culling on either side
                    # the silhouettes should agree pixel for pixel (IoU 1.000).
                    ious = []
                    for az in (0.0, 40.0, 90.0, 200.0):
                        scene.set_pose(node, rot_z(az))
                        _, depth = pyb.render(pr, scene, flags)
                        ours = renderers[1].render_orbits([refs[1]], azimuths=[az], elevations=[ELEVATION])[
                            0, 0, 0, ..., 3
                        ]
                        ious.append(mask_iou(depth > 0, ours > 127))
                    entry["silhouette_iou"] = float(np.min(ious))
                    print(
                        f"   silhouette check (no AA, no culling, 4 azimuths): worst IoU orbitnet vs pyrender "
                        f"{entry['silhouette_iou']:.3f}",
                        flush=True,
                    )

    by = {(x["method"], x["aa"], x["cull"]): x["views_per_s"] for x in entry["rows"]}
    ratios = {}
    if pyb is not None:
        ratios["batched_aa_vs_pyrender_msaa"] = (
            by["orbitnet batched", "ss2", False] / by["pyrender per view", "msaa4", True]
        )
        ratios["batched_noaa_vs_pyrender_noaa"] = (
            by["orbitnet batched", "ss1", False] / by["pyrender per view", "none", True]
        )
        ratios["batched_noaa_vs_pyrender_msaa"] = (
            by["orbitnet batched", "ss1", False] / by["pyrender per view", "msaa4", True]
        )
        ratios["batched_aa_vs_pyrender_msaa_nocull"] = (
            by["orbitnet batched", "ss2", False] / by["pyrender per view", "msaa4", False]
        )
        ratios["batched_noaa_vs_pyrender_noaa_nocull"] = (
            by["orbitnet batched", "ss1", False] / by["pyrender per view", "none", False]
        )
    ratios["batched_vs_per_view_aa"] = by["orbitnet batched", "ss2", False] / by["orbitnet per view", "ss2", False]
    ratios["batched_vs_per_view_noaa"] = by["orbitnet batched", "ss1", False] / by["orbitnet per view", "ss1", False]
    entry["ratios"] = ratios
    entry["triangles_per_s_batched_aa"] = by["orbitnet batched", "ss2", False] * tri[2]
    for k, v in ratios.items():
        print(f"   ratio {k:<38} {v:6.1f}x")
    results.append(entry)


def print_table(results: list) -> None:
    print(
        "\n| mesh | triangles | method | anti-aliasing | back-face culling | views/s | vs pyrender default, same AA |"
    )
    print("|---|---:|---|---|---|---:|---:|")
    for e in results:
        py = {
            r["aa"] != "none": r["views_per_s"] for r in e["rows"] if r["method"].startswith("pyrender") and r["cull"]
        }
        for r in e["rows"]:
            aa_on = r["aa"] not in ("ss1", "none")
            rel = f"{r['views_per_s'] / py[aa_on]:.1f}x" if aa_on in py else "-"
            tris = e["triangles_pyrender"] if r["method"].startswith("pyrender") else e["triangles_orbitnet"]
            other = r.get("other_load") or 0.0
            flag = " (disturbed)" if other > 0.1 else ""
            print(
                f"| {e['mesh']} | {tris} | {r['method']} | {r['anti_aliasing']} | {'yes' if r['cull'] else 'no'} "
                f"| {r['views_per_s']:.0f}{flag} | {rel} |"
            )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mesh", default=DEFAULT_MESH, help="TORCS AC3D car (.acc/.ac); default car1-trb1")
    ap.add_argument(
        "--quick",
        action="store_true",
        help="fewer repetitions (a rough figure in about 50 s instead of about 80 s on 2 cores)",
    )
    ap.add_argument("--json", metavar="OUT", help="write the figures to this JSON file")
    ap.add_argument("--backend", default="auto", help="orbitnet backend (default auto)")
    ap.add_argument("--no-pyrender", action="store_true", help="skip the pyrender baseline")
    ap.add_argument(
        "--bare-gl",
        action="store_true",
        help="instead: orbitnet batched against the bare-GL baseline (bare_gl.py), interleaved, on the "
        "issue's three meshes (--mesh, Trigger Rally cordo_wrc, a tetrahedron)",
    )
    ap.add_argument("--rounds", type=int, default=6, help="--bare-gl: interleaved rounds (default 6)")
    ap.add_argument("--msaa", action="store_true", help="--bare-gl: also msaa4 against ssaa2 (quality vs ssaa4, speed)")
    ap.add_argument("--glprobe", metavar="EXE", help="--bare-gl: also run this build of ../shared/tools/glprobe.cpp")
    args = ap.parse_args()
    if args.bare_gl:
        return bare_gl_main(args)

    reps = {"batched": 3, "per_view": 1, "pyrender": 1} if args.quick else {"batched": 10, "per_view": 3, "pyrender": 2}
    t_start = time.perf_counter()
    extra = {"samples": 1} if "samples" in inspect.signature(Renderer).parameters else {}  # no MSAA on top
    renderers = {ss: Renderer(size=SIZE, backend=args.backend, supersample=ss, **extra) for ss in (2, 1)}
    ours_info = renderers[2].info()

    pyb = pinfo = None
    skipped = "--no-pyrender" if args.no_pyrender else None
    if not args.no_pyrender:
        try:
            pyb = PyrenderBench()
            probe = pyb.renderer(True)
            pyb.render(probe, pyb.scene(baseline_from_arrays("probe", *_tetra()))[0])
            pinfo = pyb.info(probe)
        except Exception as exc:  # noqa: BLE001
            pyb = None
            if (
                os.environ.get("PYOPENGL_PLATFORM") == "egl"
                and not os.environ.get("_RENDER_BENCH_RETRY")
                and not isinstance(exc, ImportError)
            ):
                print(
                    f"pyrender on EGL failed ({exc!r}); rerunning with PYOPENGL_PLATFORM=osmesa",
                    file=sys.stderr,
                    flush=True,
                )
                env = dict(os.environ, PYOPENGL_PLATFORM="osmesa", _RENDER_BENCH_RETRY="1")
                os.execve(sys.executable, [sys.executable] + sys.argv, env)
            # (pyrender 0.1.45's osmesa platform also needs a newer PyOpenGL than 3.1.0.)
            skipped = f"pyrender unavailable on {os.environ.get('PYOPENGL_PLATFORM')}: {exc!r}"

    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.platform()}; "
        f"load average {os.getloadavg()[0]:.2f} at start"
    )
    print(
        f"orbitnet: {_git_state()}; LP_NUM_THREADS={os.environ.get('LP_NUM_THREADS', 'unset')} "
        f"(llvmpipe's rasteriser threads, shared by both renderers of this process)"
    )
    print(
        f"numpy {np.__version__}; views {SIZE}x{SIZE}, K={K}, batch {BATCH}, elevation {ELEVATION:g}, "
        f"{VIEWS} views a repetition; repetitions {reps} after one warm-up"
    )
    print(
        f"orbitnet: backend {ours_info['backend']} ({ours_info.get('device')}), "
        f"GL_RENDERER {ours_info['gl_renderer']}, GL {ours_info['gl_version']}"
    )
    if pyb is None:
        print(f"pyrender baseline skipped ({skipped})")
    else:
        import pyrender

        print(
            f"pyrender {pyrender.__version__}: PYOPENGL_PLATFORM={pinfo['platform']}, GL_RENDERER {pinfo['gl_renderer']}, "
            f"GL {pinfo['gl_version']}, main framebuffer {pinfo.get('samples')} samples (hard-coded 4x MSAA); "
            f"back-face culling on by default (rows without it use SKIP_CULL_FACES; orbitnet culls only "
            f"with cull_backfaces=True); "
            f"each render() reads back RGB + depth"
        )
        if pyb.patched_infty:
            print(f"(numpy {np.__version__} has no np.infty, which pyrender 0.1.45 uses: aliased to np.inf at runtime)")

    results: list = []
    torcs = Path(args.mesh)
    bench_mesh(
        f"TORCS {torcs.stem}",
        lambda r: r.load(str(torcs)),
        baseline_from_ac3d(str(torcs)),
        renderers,
        pyb,
        reps,
        results,
    )
    car = meshes.procedural_car(0)
    bench_mesh(
        "procedural_car(0)",
        lambda r: r.add_mesh(car.vertices, car.faces, car.colors, name="car"),
        baseline_from_arrays("procedural_car(0)", car.vertices, car.faces, car.colors),
        renderers,
        pyb,
        reps,
        results,
    )

    print_table(results)
    elapsed = time.perf_counter() - t_start
    worst = max((r.get("other_load") or 0.0) for e in results for r in e["rows"])
    print(
        f"\ntotal {elapsed:.0f} s; load average {os.getloadavg()[0]:.2f}; other processes kept up to "
        f"{worst:.1f} cores busy during a measurement"
        + ("  ** figures disturbed: rerun on an idle machine **" if worst > 0.1 else " (idle machine)")
    )
    if args.json:
        doc = {
            "machine": {"cores": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version()},
            "git": _git_state(),
            "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS"),
            "orbitnet": ours_info,
            "pyrender": pinfo,
            "pyrender_skipped": skipped,
            "config": {
                "size": SIZE,
                "K": K,
                "batch": BATCH,
                "elevation": ELEVATION,
                "views_per_rep": VIEWS,
                "repetitions": reps,
                "quick": args.quick,
            },
            "results": results,
            "seconds": elapsed,
        }
        Path(args.json).write_text(json.dumps(doc, indent=2, default=float) + "\n")
        print(f"wrote {args.json}")
    return 0


def bare_gl_main(args) -> int:
    """``--bare-gl``: the interleaved comparison of bare_gl_bench.py, its rows as JSON with --json."""
    import bare_gl_bench

    calls = 1 if args.quick else 2
    print(
        f"orbitnet: {_git_state()}; load average {os.getloadavg()[0]:.2f}; views {SIZE}x{SIZE}, K={K}, batch "
        f"{BATCH}, elevation {ELEVATION:g}; {args.rounds} interleaved rounds of {calls} call(s) each side",
        flush=True,
    )
    rows = bare_gl_bench.compare(sys.modules[__name__], args.mesh, args.rounds, calls, args.glprobe, args.backend)
    aa_rows = (
        bare_gl_bench.antialias_compare(sys.modules[__name__], args.mesh, args.rounds, args.backend)
        if args.msaa
        else []
    )
    print(f"load average {os.getloadavg()[0]:.2f} at the end (figures: ratios within a round; views/s are this run's)")
    if args.json:
        Path(args.json).write_text(
            json.dumps({"git": _git_state(), "bare_gl": rows, "antialias": aa_rows}, indent=2, default=float) + "\n"
        )
    return 0


def _git_state() -> str:
    """The commit measured (and whether the working tree differs from it): the figures depend on it."""
    import subprocess

    try:
        head = subprocess.run(
            ["git", "-C", str(REPO), "log", "-1", "--format=%h %cs %s"], capture_output=True, text=True, timeout=10
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(REPO), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "commit unknown"
    return f"commit {head[:70]}" + (" + uncommitted changes" if dirty else "")


def _tetra():
    t = meshes.tetrahedron()
    return t.vertices, t.faces, t.colors if t.colors is not None else np.full((len(t.vertices), 4), 200, np.uint8)


if __name__ == "__main__":
    sys.exit(main())
