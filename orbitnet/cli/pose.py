"""``orbitnet compare`` (pose differences) and ``orbitnet pose`` (absolute azimuths) of car images."""

from __future__ import annotations

import argparse
import re
import sys
import textwrap
from pathlib import Path
from typing import Callable, NamedTuple, Optional

import numpy as np

from .common import check_output_file, load_estimator, model_parent, renderer_parent

__all__ = ["COMPARE_CHUNK", "ORBIT_PLOT_THUMBNAILS", "CONFIDENCE_COLUMNS", "add_pose_parsers"]

COMPARE_CHUNK = 256  # test images read and encoded at a time: memory stays flat over large folders
ORBIT_PLOT_THUMBNAILS = 72  # with more test views, the latent-pose plot draws points only


def _compare_inputs(paths: list[str]) -> list[Path]:
    """The test views of ``compare`` and ``pose``: files as given, folders as their image files, sorted."""
    from ..constants import IMAGE_SUFFIXES

    out: list[Path] = []
    for text in paths:
        p = Path(text)
        if p.is_dir():
            found = sorted(
                (q for q in p.iterdir() if q.is_file() and q.suffix.lower() in IMAGE_SUFFIXES), key=_natural_key
            )
            if not found:
                raise ValueError(f"{text}: the folder holds no image file ({' '.join(sorted(IMAGE_SUFFIXES))})")
            out.extend(found)
        elif p.exists():
            out.append(p)
        else:
            raise ValueError(f"{text}: no such file or folder")
    return out


def _natural_key(path: Path) -> tuple:
    """Sort key, case-insensitive, with numbers in numeric order: a5.png, a30.png, A30b.png, a120.png.

    ``re.split`` with a group puts the digit runs at the odd places; the name itself breaks ties
    (``A.png`` and ``a.png``), so the order never depends on the folder's listing.
    """
    parts = re.split(r"(\d+)", path.name)
    return tuple((0, int(t), "") if i % 2 else (1, 0, t.lower()) for i, t in enumerate(parts) if t), path.name


def _azimuth(reference: float, difference: float) -> float:
    """theta_B = theta_A + (theta_B - theta_A), in [0, 360)."""
    from ..pose import wrap_azimuth

    return wrap_azimuth(reference + difference)


def _check_table_outputs(args) -> None:
    """Refuse unwritable --plot / --csv paths of ``compare`` and ``pose`` before the model loads."""
    if args.plot:
        check_output_file("--plot", args.plot, "the PNG file to write")
    if args.csv:
        check_output_file("--csv", args.csv)


def _cmd_compare(args) -> int:
    tests = _compare_inputs(args.b)
    ref = args.reference_azimuth
    if ref is not None and not np.isfinite(ref):
        raise ValueError(f"--reference-azimuth must be a finite angle in degrees, got {ref}")
    _check_table_outputs(args)
    est = load_estimator(args)
    if est is None:
        return 1
    if len(args.b) == 1 and not Path(args.b[0]).is_dir():  # one file: the pair's full report
        return _compare_two(args, est, tests[0])
    return _compare_many(args, est, tests)


def _cmd_pose(args) -> int:
    from ..pose import wrap_azimuth

    images = _compare_inputs(args.images)
    if not (np.isfinite(args.elevation) and -90.0 <= args.elevation <= 90.0):
        raise ValueError(f"--elevation must be within [-90, 90] degrees, got {args.elevation}")
    _check_table_outputs(args)
    est = load_estimator(args)
    if est is None:
        return 1
    from ..render import Renderer

    view, orbit = est.reference(
        args.elevation, Renderer(size=est.image_size, backend=args.backend, device=args.gl_device)
    )
    columns = [
        _Column("azimuth", "azimuth_fourier", lambda c, i: wrap_azimuth(float(c.degrees_fourier[i])), 2),
        _Column("bin", "azimuth_bin", lambda c, i: wrap_azimuth(float(c.degrees[i])), 1),
        _Column("parabolic", "azimuth_parabolic", lambda c, i: wrap_azimuth(float(c.degrees_parabolic[i])), 2),
    ]
    title = [
        f"azimuth of {len(images)} image{'s' if len(images) > 1 else ''}, gauged against the built-in "
        f"reference car at azimuth 0, elevation {args.elevation:g} (paper section 3.5)",
        "degrees in [0, 360): 0 = the camera faces the car's front, 90 = it sees the car's right side; "
        "azimuth = the sub-bin (Fourier) estimate, bin = the paper's",
    ]
    return _view_table(
        args,
        est,
        images,
        (view, orbit, "absolute"),
        "image",
        columns,
        title,
        f"latent pose of the reference car (view 0, azimuth 0) and {len(images)} images",
    )


def _compare_two(args, est, b: Path) -> int:
    c = est.compare(args.a, b)
    K = c.K
    print(f"pose difference theta_B - theta_A of B = {b} from A = {args.a}")
    print("degrees, counter-clockwise seen from above, in (-180, 180]:")
    rows = [
        (
            f"orbit bin (paper: delta* = {int(c.delta[0])} of {K}, -delta* x {360 / K:g})",
            f"{float(c.degrees[0]):+8.2f}",
        ),
        ("sub-bin, Fourier fit of M", f"{float(c.degrees_fourier[0]):+8.2f}"),
        ("sub-bin, parabolic peak of M", f"{float(c.degrees_parabolic[0]):+8.2f}"),
        ("undirected orbit metric (paper)", f"{float(c.undirected_degrees[0]):8.2f}"),
    ]
    if args.reference_azimuth is not None:
        rows.append(
            (
                f"azimuth of B, A at {args.reference_azimuth:g} (Fourier)",
                f"{_azimuth(args.reference_azimuth, float(c.degrees_fourier[0])):8.2f}",
            )
        )
    width = max(len(r[0]) for r in rows)
    for label, value in rows:
        print(f"  {label:<{width}} {value}")
    conf = est.confidence_of(c, "relative")
    if _confidence_note(est):
        print(
            f"  confidence: P(error <= 15°) {100 * conf.confidence[0]:.0f}%, P(front/back flip) {100 * conf.p_flip[0]:.0f}%"
        )
    if conf.likely_flip[0]:
        print(f"orbitnet: warning: this estimate {_FLIP_WARNING}", file=sys.stderr)
    if float(c.amplitude[0]) <= 1e-6:
        print(
            "orbitnet: warning: the orbit metric is flat (a latent pose near 0): the direction is undetermined",
            file=sys.stderr,
        )
    if args.csv:
        rows = [(b, c, 0, conf)]
        print(f"table -> {_write_table_csv(args.csv, rows, _difference_columns(args.reference_azimuth))}")
    if args.plot:
        from ..plots import plot_metric_curve

        out = plot_metric_curve(args.plot, c.curve[0], c, title=f"{Path(args.a).name} -> {b.name}")
        print(f"metric curve -> {out}")
    return 0


class _Column(NamedTuple):
    """One column of the per-view tables of ``orbitnet compare`` and ``orbitnet pose``."""

    header: str  # as printed
    csv: str  # CSV column name
    value: Callable  # (OrbitComparison, i) -> degrees
    digits: int
    signed: bool = False  # a difference in (-180, 180] (else an angle in [0, 180] or [0, 360))

    def number(self, c, i: int, digits: int) -> float:
        """The value rounded to ``digits``, wrapped again: 359.999 rounds to 0.00, not 360.00."""
        return _rounded(float(self.value(c, i)), digits, self.signed)

    def text(self, c, i: int) -> str:
        return f"{self.number(c, i, self.digits):{'+' if self.signed else ''}.{self.digits}f}"


def _difference_columns(reference: Optional[float]) -> list:
    columns = [
        _Column("bin", "degrees_bin", lambda c, i: c.degrees[i], 1, True),
        _Column("Fourier", "degrees_fourier", lambda c, i: c.degrees_fourier[i], 2, True),
        _Column("parabolic", "degrees_parabolic", lambda c, i: c.degrees_parabolic[i], 2, True),
        _Column("undirected", "undirected_degrees", lambda c, i: c.undirected_degrees[i], 2),
    ]
    if reference is not None:
        columns.append(
            _Column("azimuth", "azimuth_fourier", lambda c, i: _azimuth(reference, float(c.degrees_fourier[i])), 2)
        )
    return columns


def _compare_many(args, est, tests: list[Path]) -> int:
    """``orbitnet compare A B C ...``: every test view against A."""
    reference = args.reference_azimuth
    title = [
        f"pose differences theta_B - theta_A of {len(tests)} views B from A = {args.a}",
        "degrees, counter-clockwise seen from above, in (-180, 180]; bin = the paper's estimate, "
        "Fourier and parabolic = sub-bin" + ("" if reference is None else f"; azimuth with A at {reference:g}"),
    ]
    view, _ = est.prepare(args.a)  # (1, 3, S, S)
    return _view_table(
        args,
        est,
        tests,
        (view, est.orbits(view), "relative"),
        "B",
        _difference_columns(reference),
        title,
        f"latent pose of A = {Path(args.a).name} (view 0) and {len(tests)} views",
    )


def _read_chunk(est, paths: list[Path], names: list[str], skipped: list[Path]):
    """The views of ``paths`` that can be read, prepared: (paths, names, images (n, 3, S, S)); the others
    are warned about and added to ``skipped``."""
    chunk, names_chunk, images = [], [], []
    for path, name in zip(paths, names):
        try:  # one image at a time: a file that cannot be read costs its row, not the run
            images.append(est.prepare(path)[0])  # (1, 3, S, S)
        except (ValueError, OSError) as e:
            print(f"orbitnet: warning: {e}: skipped", file=sys.stderr)
            skipped.append(path)
            continue
        chunk.append(path)
        names_chunk.append(name)
    return chunk, names_chunk, images


def _view_table(
    args, est, tests: list[Path], reference, label: str, columns: list, title: list, plot_title: str
) -> int:
    """Every test view against one reference orbit, a row each, printed as the views are encoded.

    ``reference`` is ``(view, orbit, task)``: the reference's view and orbit and the task of the
    confidence calibration (``"relative"`` or ``"absolute"``). The views are read and encoded
    COMPARE_CHUNK at a time, so memory stays flat over large folders; ``--csv`` and ``--plot``
    of ``args`` are written at the end.
    """
    import torch

    from ..pose import compare_orbits

    ref_view, ref_orbit, task = reference
    calibrated = _confidence_note(est)
    names = [str(t) for t in tests]
    width = max(len(label), min(max(len(n) for n in names), 48))
    for line in title:
        print(line)
    heads = [col.header for col in columns] + (["conf", "P(flip)"] if calibrated else [])
    print(f"  {label:<{width}}" + "".join(f" {h:>{max(8, len(h))}}" for h in heads))
    results, poses, thumbs, flat, skipped, flips = [], [ref_orbit[:, 0]], [ref_view], 0, [], 0
    for start in range(0, len(tests), COMPARE_CHUNK):
        chunk, names_chunk, images = _read_chunk(
            est, tests[start : start + COMPARE_CHUNK], names[start : start + COMPARE_CHUNK], skipped
        )
        if not chunk:
            continue
        x = torch.cat(images)  # (n, 3, S, S)
        X = est.orbits(x)  # (n, K, 2)
        c = compare_orbits(ref_orbit, X, est.K)
        conf = est.confidence_of(c, task)
        poses.append(X[:, 0])
        if len(tests) <= ORBIT_PLOT_THUMBNAILS:
            thumbs.append(x)
        for i, path in enumerate(chunk):
            results.append((path, c, i, conf))
            undetermined = float(c.amplitude[i]) <= 1e-6
            flat += undetermined
            flips += bool(conf.likely_flip[i])
            row = "".join(f" {col.text(c, i):>{max(8, len(col.header))}}" for col in columns)
            row += _confidence_cells(conf, i) if calibrated else ""
            marks = (" ?" if undetermined else "") + (" !" if conf.likely_flip[i] else "")
            print(f"  {_clip(names_chunk[i], width):<{width}}{row}{marks}", flush=True)
    if flips:
        print(f"orbitnet: warning: {flips} of {len(tests)} views (marked !) {_FLIP_WARNING}", file=sys.stderr)
    if flat:
        print(
            f"orbitnet: warning: {flat} of {len(tests)} views (marked ?) have a flat orbit metric "
            f"(a latent pose near 0): their direction is undetermined",
            file=sys.stderr,
        )
    if args.csv and results:
        print(f"table -> {_write_table_csv(args.csv, results, columns)}")
    if args.plot and results:
        from ..plots import plot_orbit

        images = torch.cat(thumbs) if len(tests) <= ORBIT_PLOT_THUMBNAILS else None  # (1 + N, 3, S, S)
        print(f"latent poses -> {plot_orbit(args.plot, torch.cat(poses).numpy(), images, K=est.K, title=plot_title)}")
    if skipped:
        print(
            f"orbitnet: error: {len(skipped)} of {len(tests)} images could not be read (warned above)", file=sys.stderr
        )
        return 1
    return 0


def _rounded(value: float, digits: int, signed: bool) -> float:
    """``value`` rounded, then put back in (-180, 180] (signed) or below 360; never -0.0."""
    v = round(value, digits)
    if signed and v <= -180.0:
        v += 360.0
    elif not signed and v >= 360.0:
        v -= 360.0
    return v + 0.0


def _clip(text: str, width: int) -> str:
    """``text`` cut to ``width`` characters from the left (the end of a path says the most)."""
    return text if len(text) <= width else "..." + text[len(text) - width + 3 :]


def _write_table_csv(path: str, results, columns: list) -> str:
    """One row per test view: image, the columns, the metric's amplitude and the confidence (empty
    without a calibration); written whole, then renamed."""
    import csv

    from ..io import atomic_write

    with atomic_write(path, newline="") as f:  # makes the folder, as --plot does
        w = csv.writer(f)
        w.writerow(["image", *(col.csv for col in columns), "amplitude", *CONFIDENCE_COLUMNS])
        for image, c, i, conf in results:
            cells = [f"{float(conf.confidence[i]):.4f}", f"{float(conf.p_flip[i]):.4f}", int(conf.likely_flip[i])]
            w.writerow(
                [
                    str(image),
                    *(f"{col.number(c, i, 4):.4f}" for col in columns),
                    f"{float(c.amplitude[i]):.6g}",
                    *(cells if conf.calibrated else ["", "", ""]),
                ]
            )
    return str(Path(path))


#: The confidence columns of the CSV tables (empty where the model carries no calibration).
CONFIDENCE_COLUMNS = ("confidence", "p_flip", "likely_flip")

_FLIP_WARNING = (
    "may well be a front/back flip: P(flip) >= P(error <= 15°), the opposite direction is as likely as this one"
)


def _confidence_note(est) -> bool:
    """Whether ``est`` has a calibrated confidence; says on stderr what is missing when it has none."""
    if est.calibration is not None:
        return True
    print(
        "orbitnet: note: confidence unavailable: the model carries no calibration (fit one with "
        "`orbitnet calibrate MODEL --meshes VAL -o OUT.pt`); the CSV's confidence columns stay empty",
        file=sys.stderr,
    )
    return False


def _confidence_cells(conf, i: int) -> str:
    return f" {100 * conf.confidence[i]:>7.1f}%" + f" {100 * conf.p_flip[i]:>7.1f}%"


def add_pose_parsers(sub) -> None:
    """``compare`` and ``pose`` on the subcommand action ``sub``."""
    model = model_parent()
    _add_compare_parser(sub, model)
    _add_pose_parser(sub, model)


def _add_compare_parser(sub, model) -> None:
    """``compare``: signed pose differences between a reference view and test views."""
    p = sub.add_parser(
        "compare",
        parents=[model],
        help="signed pose difference between two or more images",
        description=textwrap.fill(
            "Generate the orbits of views of a car and compare them with the orbit "
            "metric: prints theta_B - theta_A in degrees (counter-clockwise seen from "
            "above), as the paper's bin estimate and two sub-bin estimates. With several "
            "test views, or a folder of images, a table of one row each, all against A; "
            "an image that cannot be read is then skipped with a warning (exit status 1).",
            80,
        ),
        epilog="examples:\n"
        "  orbitnet compare a.png b.png --plot curve.png     one pair, with M(delta)\n"
        "  orbitnet compare front.png turntable/ --reference-azimuth 0 --csv poses.csv\n"
        "      every image of a folder against a view known to be at 0 degrees",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("a", metavar="A.png", help="reference view")
    p.add_argument(
        "b",
        metavar="B.png",
        nargs="+",
        help="test view(s): image files, or folders whose image files (sorted by name, "
        "numbers in numeric order) are each compared with A",
    )
    p.add_argument(
        "--reference-azimuth",
        dest="reference_azimuth",
        type=float,
        metavar="DEG",
        help="the azimuth of A, if known: also print each test view's absolute azimuth "
        "(A's plus the Fourier estimate, in [0, 360))",
    )
    p.add_argument("--csv", metavar="OUT.csv", help="also write the estimates, one row per test view")
    p.add_argument(
        "--plot",
        metavar="OUT.png",
        help="also plot the orbit metric curve M(delta) (one test view) or the latent poses "
        "of A and all test views around the orbit circle (several)",
    )
    p.set_defaults(func=_cmd_compare)


def _add_pose_parser(sub, model) -> None:
    """``pose``: absolute azimuths against the synthetic reference view."""
    p = sub.add_parser(
        "pose",
        parents=[model, renderer_parent()],
        help="absolute azimuth of car images (no reference image needed)",
        description=textwrap.fill(
            "Estimate the azimuth of the car in each image by comparing its orbit with "
            "the orbit of a rendered view of the built-in reference car at azimuth 0, "
            "the synthetic reference of the paper's section 3.5 (and of `orbitnet eval`). "
            "Images are scaled to the model's size and padded square; crop them to the "
            "car first. The renderer options are those of the reference view.",
            80,
        ),
        epilog="examples:\n"
        "  orbitnet pose photo.jpg\n"
        "  orbitnet pose crops/ --elevation 20 --csv azimuths.csv --plot poses.png",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "images",
        metavar="IMAGE",
        nargs="+",
        help="image files, or folders whose image files (sorted by name, numbers in numeric order) are each estimated",
    )
    p.add_argument(
        "--elevation",
        type=float,
        default=10.0,
        metavar="DEG",
        help="camera elevation of the reference view, degrees; best near the images' own (default: 10)",
    )
    p.add_argument("--csv", metavar="OUT.csv", help="also write the estimates, one row per image")
    p.add_argument(
        "--plot",
        metavar="OUT.png",
        help="also plot the latent poses of the reference and all images around the orbit circle",
    )
    p.set_defaults(func=_cmd_pose)
