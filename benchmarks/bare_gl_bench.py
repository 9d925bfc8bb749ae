"""orbitnet batched against the bare-GL baseline (bare_gl.py), interleaved in one process.

Run through ``render_bench.py --bare-gl`` (see its docstring). For each mesh and anti-aliasing mode
(none, supersampling 2) both render ``16 x 36`` views at 64x64, elevation 20, in rounds that
alternate which goes first (A B, B A, ...); the figure is the median over rounds of orbitnet's
views/s over the baseline's in the same round, so a machine busy with other work moves both alike.
``--glprobe PATH`` also runs the team's probe (``../shared/tools/glprobe.cpp``, built by the user)
between rounds and prints the baseline against it: the baseline must reproduce the probe.
"""

from __future__ import annotations

import re
import statistics
import subprocess
import time
from pathlib import Path

import numpy as np
from bare_gl import BareGL

SIZE, K, BATCH, ELEVATION = 64, 36, 16, 20.0
TRIGGER_CAR = "/work/cars/trigger/cordo_wrc/cordo_wrc.obj"


def read_obj(path: str) -> tuple[np.ndarray, np.ndarray]:
    """Positions and fan-triangulated faces of an OBJ file (``v`` and ``f`` lines only)."""
    v, f = [], []
    for line in Path(path).read_text(errors="replace").splitlines():
        tok = line.split()
        if not tok:
            continue
        if tok[0] == "v":
            v.append([float(x) for x in tok[1:4]])
        elif tok[0] == "f":
            refs = [int(t.split("/")[0]) for t in tok[1:]]
            refs = [r - 1 if r > 0 else len(v) + r for r in refs]
            f += [(refs[0], refs[j], refs[j + 1]) for j in range(1, len(refs) - 1)]
    return np.array(v, np.float32), np.array(f, np.int64)


def bare_mesh(groups) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One (positions, normals, faces) from render_bench's BaselineMesh groups."""
    vs, ns, fs, base = [], [], [], 0
    for v, n, f, _ in groups:
        vs.append(v)
        ns.append(n)
        fs.append(f.astype(np.int64) + base)
        base += len(v)
    return np.concatenate(vs), np.concatenate(ns), np.concatenate(fs)


def meshes_of_the_issue(rb, torcs: str, scratch: Path) -> list[tuple[str, object, tuple, tuple]]:
    """(label, orbitnet loader, bare-GL triangles, (file, up axis) for glprobe) of the issue's meshes."""
    from orbitnet import meshes

    torcs_mesh = bare_mesh(rb.baseline_from_ac3d(torcs).groups)
    out = [("TORCS " + Path(torcs).stem, lambda r: r.load(torcs), torcs_mesh, (torcs, "y"))]
    if Path(TRIGGER_CAR).exists():
        v, f = read_obj(TRIGGER_CAR)
        v = v @ np.array([[0, 0, -1], [-1, 0, 0], [0, 1, 0]], np.float32).T  # +y up, front -z -> z up, front +x
        f = f[rb.drop_degenerate(v, f)]
        v = rb.normalise(v, f)
        out.append(
            (
                "Trigger Rally cordo_wrc",
                lambda r: r.load(TRIGGER_CAR, up="y", forward="-z"),
                (v, rb.smooth_normals(v, f), f),
                (TRIGGER_CAR, "y"),
            )
        )
    t = meshes.tetrahedron()
    v = rb.normalise(np.asarray(t.vertices, np.float32), np.asarray(t.faces))
    obj = scratch / "tetrahedron.obj"  # for glprobe, which reads files
    obj.write_text(
        "".join(f"v {x} {y} {z}\n" for x, y, z in t.vertices)
        + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in t.faces)
    )
    out.append(
        ("tetrahedron", lambda r: r.add(t), (v, rb.smooth_normals(v, t.faces), np.asarray(t.faces)), (str(obj), "z"))
    )
    return out


def _timed(fn, calls: int) -> float:
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    return calls * BATCH * K / (time.perf_counter() - t0)


def glprobe_views_per_s(exe: str, mesh: str, supersample: int, up: str, batches: int) -> float:
    env = {"SS": str(supersample), "UP": up, "PATH": "/usr/bin:/bin"}
    text = subprocess.run([exe, mesh, str(BATCH), str(batches)], env=env, capture_output=True, text=True).stdout
    return float(re.search(r"atlas instanced: ([0-9.]+) views/s", text).group(1))


def compare(rb, torcs: str, rounds: int, calls: int, glprobe: str | None, backend: str) -> list[dict]:
    """Interleaved rounds of the bare-GL baseline and orbitnet batched; prints and returns the rows."""
    import tempfile

    from orbitnet.render import Renderer

    rows = []
    scratch = Path(tempfile.mkdtemp(prefix="bare_gl_"))
    for label, load, (v, n, f), (probe_file, probe_up) in meshes_of_the_issue(rb, torcs, scratch):
        for ss, aa in ((1, "none"), (2, "ssaa2")):
            bare = BareGL(SIZE, ss)
            bare.upload(v, n, f)
            ours = Renderer(size=SIZE, antialias=aa, backend=backend)
            m = load(ours)
            out = np.empty((BATCH, 1, K, SIZE, SIZE, 4), np.uint8)

            def orbitnet():
                ours.render_orbits([m] * BATCH, azimuths=K, elevations=[ELEVATION], out=out)

            def baseline():
                bare.render(BATCH, K, ELEVATION)

            baseline()
            orbitnet()
            b_fig, o_fig, ratios = [], [], []
            for i in range(rounds):
                pair = (baseline, orbitnet) if i % 2 == 0 else (orbitnet, baseline)
                got = {fn: _timed(fn, calls) for fn in pair}
                b_fig.append(got[baseline])
                o_fig.append(got[orbitnet])
                ratios.append(got[orbitnet] / got[baseline])
            row = {
                "mesh": label,
                "anti_aliasing": aa,
                "triangles_orbitnet": m.triangles,
                "triangles_bare_gl": bare.triangles,
                "bare_gl_views_per_s": statistics.median(b_fig),
                "orbitnet_views_per_s": statistics.median(o_fig),
                "ratio": statistics.median(ratios),
                "ratio_range": (min(ratios), max(ratios)),
            }
            if glprobe:
                probe, mine = [], []
                # glprobe has no warm-up: enough batches (about 2 s) that its shader compilation is noise.
                batches = max(4, round(2.0 * row["bare_gl_views_per_s"] / (BATCH * K)))
                for i in range(rounds):
                    if i % 2:
                        mine.append(_timed(baseline, calls))
                    probe.append(glprobe_views_per_s(glprobe, probe_file, ss, probe_up, batches))
                    if not i % 2:
                        mine.append(_timed(baseline, calls))
                if probe:
                    row["glprobe_views_per_s"] = statistics.median(probe)
                    row["bare_gl_vs_glprobe"] = statistics.median(a / b for a, b in zip(mine, probe))
            rows.append(row)
            probe_text = f"; bare GL / glprobe {row['bare_gl_vs_glprobe']:.2f}x" if "bare_gl_vs_glprobe" in row else ""
            print(
                f"   {label:<26} {aa:<6} {m.triangles:>5} tris: bare GL {row['bare_gl_views_per_s']:7.0f}, orbitnet "
                f"{row['orbitnet_views_per_s']:7.0f} views/s; orbitnet / bare GL {row['ratio']:.2f}x "
                f"({row['ratio_range'][0]:.2f}..{row['ratio_range'][1]:.2f}, {rounds} rounds){probe_text}",
                flush=True,
            )
            ours.unload(m)
    return rows


def edge_mask(reference: np.ndarray) -> np.ndarray:
    """Pixels whose 3x3 neighbourhood in `reference` (..., H, W, 4) spans more than 32 levels in any channel."""
    r = reference.astype(np.int16)
    pad = np.pad(r, [(0, 0)] * (r.ndim - 3) + [(1, 1), (1, 1), (0, 0)], mode="edge")
    h, w = r.shape[-3], r.shape[-2]
    shifted = [pad[..., i : i + h, j : j + w, :] for i in range(3) for j in range(3)]
    return (np.max(shifted, axis=0) - np.min(shifted, axis=0)).max(-1) > 32


def antialias_compare(rb, torcs: str, rounds: int, backend: str) -> list[dict]:
    """msaa4 against ssaa2: mean |difference| to ssaa4 (all values / edge pixels) and speed, interleaved."""
    import tempfile

    from orbitnet.render import Renderer

    rows = []
    for label, load, _, _ in meshes_of_the_issue(rb, torcs, Path(tempfile.mkdtemp(prefix="bare_gl_"))):
        renderers = {aa: Renderer(size=SIZE, antialias=aa, backend=backend) for aa in ("ssaa2", "msaa4", "ssaa4")}
        refs = {aa: load(r) for aa, r in renderers.items()}
        images = {
            aa: r.render_orbits([refs[aa]], azimuths=12, elevations=[0, 20, 40]).astype(np.int16)
            for aa, r in renderers.items()
        }
        edges = edge_mask(images["ssaa4"])
        row = {"mesh": label}
        for aa in ("ssaa2", "msaa4"):
            d = np.abs(images[aa] - images["ssaa4"])
            row[f"{aa}_all"], row[f"{aa}_edges"] = float(d.mean()), float(d[edges].mean())
        out = np.empty((BATCH, 1, K, SIZE, SIZE, 4), np.uint8)
        times: dict = {"ssaa2": [], "msaa4": []}
        for i in range(rounds):
            for aa in ("ssaa2", "msaa4") if i % 2 == 0 else ("msaa4", "ssaa2"):
                t0 = time.perf_counter()
                renderers[aa].render_orbits([refs[aa]] * BATCH, azimuths=K, elevations=[ELEVATION], out=out)
                times[aa].append(time.perf_counter() - t0)
        row["msaa4_time_vs_ssaa2"] = statistics.median(a / b for a, b in zip(times["msaa4"], times["ssaa2"]))
        rows.append(row)
        print(
            f"   {label:<26} vs ssaa4, mean |diff| all / edges: ssaa2 {row['ssaa2_all']:.2f} / {row['ssaa2_edges']:.2f}, "
            f"msaa4 {row['msaa4_all']:.2f} / {row['msaa4_edges']:.2f}; msaa4 time / ssaa2 time "
            f"{row['msaa4_time_vs_ssaa2']:.2f}x ({rounds} rounds)",
            flush=True,
        )
    return rows
