"""The ``orbitnet`` command line: ``orbitnet <command> --help`` explains each command."""
from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from ._version import __version__

MESH_SUFFIXES = {".obj", ".gltf", ".glb", ".ac", ".acc", ".ac3d", ".ply", ".fbx", ".dae", ".3ds",
                 ".stl", ".off", ".blend", ".x", ".lwo", ".ms3d", ".md2", ".md3", ".b3d", ".3mf"}


def _renderer_parent() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    g = p.add_argument_group("renderer")
    g.add_argument("--backend", default="auto",
                   help="GL backend: auto (EGL device, EGL surfaceless, OSMesa), egl, egl-device, "
                        "egl-surfaceless, osmesa (default: auto; ORBITNET_GL_BACKEND applies to auto)")
    g.add_argument("--device", type=int, default=None, help="EGL device index (default: first hardware GPU)")
    return p


def _parse_elevations(text: str) -> list[float]:
    try:
        if ":" in text:
            parts = [float(x) for x in text.split(":")]
            start, stop = parts[0], parts[1]
            step = parts[2] if len(parts) > 2 else 10.0
            if step <= 0 or stop < start:
                raise ValueError
            return list(np.arange(start, stop + 1e-6, step))
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"elevations must be START:STOP[:STEP] or a comma list, got {text!r}")


def _collect_meshes(inputs: list[str]) -> list[Path]:
    files: list[Path] = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            found = sorted(f for f in p.rglob("*") if f.suffix.lower() in MESH_SUFFIXES
                           and not (f.suffix.lower() == ".acc" and "-lod" in f.stem))
            if not found:
                print(f"orbitnet: warning: no mesh files under {p}", file=sys.stderr)
            files.extend(found)
        else:
            files.append(p)
    return files


def _cmd_info(args) -> int:
    from .render import Renderer, list_egl_devices

    try:
        devices = list_egl_devices()
    except Exception as e:  # EGL without device enumeration
        devices = [f"(device enumeration failed: {e})"]
    print(f"orbitnet {__version__}")
    print("EGL devices:", ", ".join(devices) or "none")
    r = Renderer(size=64, backend=args.backend, device=args.device)
    for k, v in r.info().items():
        print(f"  {k}: {v}")
    return 0


def _cmd_render(args) -> int:
    from . import meshes
    from .render import Renderer, RenderError
    from .sheets import save_contact_sheet

    r = Renderer(size=args.size, backend=args.backend, device=args.device)
    info = r.info()
    print(f"renderer: {info['backend']} {info['device']} | {info['gl_renderer']}", file=sys.stderr)
    refs, labels, failed = [], [], 0
    for name in [n for n in (args.builtin or "").split(",") if n]:
        refs.append(r.add(meshes.builtin_mesh(name)))
        labels.append(name)
    for path in _collect_meshes(args.meshes):
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                refs.append(r.load(path, up=args.up, forward=args.forward))
            for w in caught:
                print(f"orbitnet: warning: {w.message}", file=sys.stderr)
            labels.append(f"{path.stem} ({refs[-1].triangles} tri)")
        except RenderError as e:
            print(f"orbitnet: error: {e}", file=sys.stderr)
            failed += 1
    if not refs:
        print("orbitnet: nothing to render (give mesh files, directories or --builtin)", file=sys.stderr)
        return 1
    az = np.arange(args.azimuths) * 360.0 / args.azimuths
    t0 = time.perf_counter()
    imgs = r.render_orbits(refs, azimuths=args.azimuths, elevations=[args.elevation])
    dt = time.perf_counter() - t0
    out = save_contact_sheet(args.out, imgs[:, 0], labels, [f"{a:g}°" for a in az],
                             title=f"elevation {args.elevation:g}°, {info['gl_renderer']}")
    print(f"{len(refs)} meshes x {args.azimuths} views in {dt * 1000:.0f} ms -> {out}")
    return 1 if failed else 0


def _cmd_demo(args) -> int:
    from . import meshes
    from .render import Renderer
    from .sheets import save_contact_sheet

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    r = Renderer(size=64, backend=args.backend, device=args.device)
    info = r.info()
    print(f"orbitnet {__version__} demo | renderer: {info['backend']} ({info['device'] or '-'}), "
          f"GL_RENDERER {info['gl_renderer']}")
    cars = meshes.procedural_cars(args.cars, seed=args.seed)
    refs = [r.add(c) for c in cars]
    refs += [r.add(meshes.builtin_mesh(n)) for n in ("cube", "tetrahedron", "sphere")]
    labels = [f"car {i}" for i in range(len(cars))] + ["cube", "tetrahedron", "sphere"]
    K = 12
    r.render_orbits(refs[:1], azimuths=K, elevations=[20])  # warm-up
    t0 = time.perf_counter()
    imgs = r.render_orbits(refs, azimuths=K, elevations=[-10, 20, 50])
    dt = time.perf_counter() - t0
    views = imgs.shape[0] * imgs.shape[1] * imgs.shape[2]
    print(f"rendered {views} views ({len(refs)} meshes x 3 elevations x {K} azimuths) in one call: "
          f"{dt * 1000:.0f} ms, {views / dt:,.0f} views/s")
    sheet = save_contact_sheet(out / "contact_sheet.png", imgs[:, 1], labels,
                               [f"{a:g}°" for a in np.arange(K) * 360.0 / K],
                               title="built-in meshes, elevation 20°, 64x64 (orbitnet demo)")
    elev = save_contact_sheet(out / "elevations.png", imgs[0], ["-10°", "20°", "50°"],
                              [f"{a:g}°" for a in np.arange(K) * 360.0 / K], title="car 0: elevation x azimuth")
    print(f"wrote {sheet} and {elev}")
    return 0


def _cmd_data_torcs(args) -> int:
    from .torcs import extract_torcs

    try:
        files = extract_torcs(args.dest, deb=args.deb)
    except RuntimeError as e:
        print(f"orbitnet: error: {e}", file=sys.stderr)
        return 1
    print(f"{len(files)} TORCS cars in {args.dest}:")
    for f in files:
        print(f"  {f}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="orbitnet",
        description="Estimate small differences in car pose from generated orbits (BMVC 2018), "
                    "with a headless batched orbit renderer.",
        epilog="Conventions: z up, car front +x; azimuth counter-clockwise seen from above, degrees; "
               "at azimuth 0 the camera faces the car's front.")
    parser.add_argument("--version", action="version", version=f"orbitnet {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    rend = _renderer_parent()

    p = sub.add_parser("demo", parents=[rend], help="render the built-in meshes and write contact sheets",
                       description="Render built-in procedural cars and solids at three elevations in one "
                                   "batched call; print the backend and the speed; write contact sheets.")
    p.add_argument("-o", "--out", default="demo", help="output folder (default: demo)")
    p.add_argument("--cars", type=int, default=6, help="procedural cars to show (default 6)")
    p.add_argument("--seed", type=int, default=0, help="seed of the procedural cars (default 0)")
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("render", parents=[rend], help="contact sheet of meshes (files, folders, built-ins)",
                       description="Render the orbit of every mesh into one labelled contact sheet.")
    p.add_argument("meshes", nargs="*", help="mesh files or folders (any format assimp reads)")
    p.add_argument("--builtin", help="comma list of built-in meshes: car, cube, tetrahedron, quad, sphere")
    p.add_argument("-o", "--out", default="contact_sheet.png", help="output PNG (default: contact_sheet.png)")
    p.add_argument("--azimuths", type=int, default=8, help="views per orbit (default 8)")
    p.add_argument("--elevation", type=float, default=20.0, help="camera elevation in degrees (default 20)")
    p.add_argument("--size", type=int, default=96, help="view size in pixels (default 96)")
    p.add_argument("--up", default="auto", help="the files' up axis, e.g. +y (default: per format)")
    p.add_argument("--forward", default="auto", help="the files' front axis, e.g. -z (default: per format)")
    p.set_defaults(func=_cmd_render)

    p = sub.add_parser("info", parents=[rend], help="show the GL backend, device and renderer in use")
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser("data", help="fetch data sets")
    dsub = p.add_subparsers(dest="dataset", metavar="DATASET")
    t = dsub.add_parser("torcs", help="extract the 17 TORCS cars of Debian's torcs-data into DIR",
                        description="Copy the textured TORCS cars (AC3D .acc + SGI .rgb) into DIR/<car>/, "
                                    "from the installed torcs-data, a given .deb, or 'apt-get download'.")
    t.add_argument("dest", metavar="DIR")
    t.add_argument("--deb", help="an already downloaded torcs-data_*.deb")
    t.set_defaults(func=_cmd_data_torcs)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    if getattr(args, "azimuths", 1) < 1:
        parser.error(f"--azimuths must be at least 1, got {args.azimuths}")
    from .render import RenderError

    try:
        return int(args.func(args) or 0)
    except (ValueError, RenderError) as e:
        print(f"orbitnet: error: {e}", file=sys.stderr)
        return 2 if isinstance(e, ValueError) else 1
    except KeyboardInterrupt:
        print("orbitnet: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
