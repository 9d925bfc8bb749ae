"""Deformed and mirrored meshes (orbitnet.render.Deformation, renderer/src/mesh_transform.cpp):
mirror images, proportions, the unit sphere, the identity, and bad parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orbitnet import meshes
from orbitnet.render import Deformation, Renderer

from conftest import TORCS_CARS

SIDE_LIGHT = {"azimuth": 0.0}  # a light in the x-z plane: mirror-symmetric like the camera


@pytest.fixture(scope="module")
def r64():
    return Renderer(size=64)


def _boxes(*boxes):
    """Boxes ((centre), (half sizes), rgb) as one mesh's vertices, faces and vertex colours."""
    c = meshes.cube()
    v, f, col = [], [], []
    for centre, half, rgb in boxes:
        f.append(c.faces + sum(len(x) for x in v))
        v.append(c.vertices * 2 * np.array(half, np.float32) + np.array(centre, np.float32))  # cube: [-0.5, 0.5]
        col.append(np.tile([*rgb, 255], (len(c.vertices), 1)))
    return np.concatenate(v), np.concatenate(f), np.concatenate(col).astype(np.uint8)


# A long red body with a green fin on its left (+y) side towards the front: no mirror symmetry.
ASYMMETRIC = _boxes(((0, 0, 0), (1.0, 0.4, 0.3), (200, 40, 40)), ((0.6, 0.5, 0.2), (0.2, 0.3, 0.2), (40, 200, 40)))
# A box in two halves: the front (+x) green, the rear red.
TWO_HALVES = _boxes(((0.5, 0, 0), (0.5, 0.3, 0.3), (40, 200, 40)), ((-0.5, 0, 0), (0.5, 0.3, 0.3), (200, 40, 40)))


def _view(r, mesh, azimuth, elevation=20.0, cull=False):
    out = r.render_orbits([mesh], azimuths=[azimuth], elevations=[elevation], lighting=SIDE_LIGHT, cull_backfaces=cull)
    return out[0, 0, 0].astype(int)


@pytest.mark.parametrize("cull", [False, True])
def test_the_mirror_image_at_azimuth_a_is_the_original_at_minus_a_flipped(r64, cull):
    v, f, col = ASYMMETRIC
    original = r64.add_mesh(v, f, colors=col)
    mirrored = r64.add_mesh(v, f, colors=col, deform=Deformation(mirror=True))
    for a in (0.0, 30.0, 75.0, 140.0, 250.0):
        view, flipped = _view(r64, mirrored, a, cull=cull), _view(r64, original, -a, cull=cull)[:, ::-1]
        # Faces rewound and normals flipped: the same shading, and back-face culling keeps the same faces.
        assert np.abs(view - flipped).max() <= 2 and np.abs(view - flipped).mean() < 0.05, a
        assert np.abs(view - _view(r64, original, a, cull=cull)).mean() > 5, a  # the fin changed sides
    for m in (original, mirrored):
        r64.unload(m)


def test_a_mirrored_torcs_car_is_the_mirror_image(r64, torcs_dir):
    car = torcs_dir / "car1-trb1" / "car1-trb1.acc"
    original, mirrored = r64.load(car), r64.load(car, deform={"mirror": True})
    assert mirrored.triangles == original.triangles and mirrored.textures == original.textures
    for a in (20.0, 110.0, 200.0):
        view, flipped = _view(r64, mirrored, a), _view(r64, original, -a)[:, ::-1]
        # Its coplanar decals z-fight, and a mirrored triangle rounds its depth otherwise: decal
        # pixels differ about as much as between two views 0.05 degrees apart (the exact test is
        # the one above).
        noise = np.abs(_view(r64, original, a) - _view(r64, original, a + 0.05)).mean()
        assert np.abs(view - flipped).mean() <= 1.2 * noise + 0.05, a
    r64.unload(original), r64.unload(mirrored)


def test_no_deformation_leaves_every_pixel(r64):
    v, f, col = ASYMMETRIC
    refs = [r64.add_mesh(v, f, colors=col, deform=d) for d in (None, Deformation(), {"roof": 0.0, "taper": 0})]
    views = r64.render_orbits(refs, azimuths=12, elevations=[-10, 30])
    assert np.array_equal(views[0], views[1]) and np.array_equal(views[0], views[2])
    for m in refs:
        r64.unload(m)


def _inside_unit_sphere(views: np.ndarray, size: int, distance: float = 3.0, fov: float = 40.0) -> bool:
    """Every covered pixel lies within the image of the unit sphere (a disc, the camera looking at its centre)."""
    radius = size / 2 * math.tan(math.asin(1 / distance)) / math.tan(math.radians(fov / 2))
    ys, xs = np.nonzero(views[..., 3].max(axis=tuple(range(views.ndim - 3))) > 0)
    return bool(np.all(np.hypot(ys + 0.5 - size / 2, xs + 0.5 - size / 2) <= radius + 1.0))


@pytest.mark.parametrize(
    "deform",
    [
        dict(front_overhang=0.5, rear_overhang=0.5, wheelbase=0.5, roof=0.5, taper=-0.5),
        dict(front_overhang=-0.5, rear_overhang=-0.5, wheelbase=-0.5, roof=-0.5, taper=0.5, mirror=True),
    ],
)
def test_a_deformed_car_stays_inside_the_unit_sphere(r64, deform):
    car = meshes.procedural_car(3)
    plain, deformed = r64.add(car), r64.add(car, deform=deform)
    views = r64.render_orbits([plain, deformed], azimuths=24, elevations=[-60, 0, 45, 90])
    assert _inside_unit_sphere(views[1], 64)
    assert np.abs(views[1].astype(int) - views[0]).mean() > 1  # it did change
    # Unnormalised, the same stretch leaves the sphere: the check above can fail.
    v = car.vertices / np.linalg.norm(car.vertices - (car.vertices.max(0) + car.vertices.min(0)) / 2, axis=1).max()
    loose = r64.add_mesh(v, car.faces, normalize=False, deform={**deform, "roof": 0.5, "wheelbase": 0.5})
    assert not _inside_unit_sphere(r64.render_orbits([loose], azimuths=24, elevations=[-60, 0, 45, 90]), 64)
    for m in (plain, deformed, loose):
        r64.unload(m)


def _extent(view: np.ndarray) -> tuple[float, float]:
    """(width, height) of a box's silhouette in pixels: its widest row and tallest column of coverage."""
    alpha = view[..., 3] / 255.0
    return float(alpha.sum(axis=1).max()), float(alpha.sum(axis=0).max())


def test_each_stretch_changes_its_own_region(r64):
    v, f, col = TWO_HALVES
    plain = r64.add_mesh(v, f, colors=col)

    def side(**deform):  # azimuth 90: the right side, the front (+x) to the image's right
        return _view(r64, r64.add_mesh(v, f, colors=col, deform=deform), 90.0, elevation=0.0)

    def green_share(view):
        covered = view[..., 3] > 127
        return float((covered & (view[..., 1] > view[..., 0])).sum() / covered.sum())

    base = _view(r64, plain, 90.0, elevation=0.0)
    assert (
        green_share(side(front_overhang=0.5)) > green_share(base) + 0.01
    )  # the front grew (by about 0.045 of the length)
    assert green_share(side(rear_overhang=0.5)) < green_share(base) - 0.01  # the rear grew
    w, h = _extent(base)
    for deform, sign in ((dict(roof=0.5), 1), (dict(roof=-0.5), -1), (dict(wheelbase=0.5), -1)):
        dw, dh = _extent(side(**deform))
        assert sign * (dh / dw - h / w) > 0.02, deform  # taller / flatter / longer for its height
    # Front and rear overhangs are defined alike: this symmetric box stretched at the front,
    # seen from one side, is the box stretched at the rear seen from the other.
    box = _boxes(((0, 0, 0), (1.0, 0.3, 0.3), (200, 40, 40)))
    front = r64.add_mesh(*box[:2], colors=box[2], deform={"front_overhang": 0.4})
    rear = r64.add_mesh(*box[:2], colors=box[2], deform={"rear_overhang": 0.4})
    assert np.abs(_view(r64, front, 90.0) - _view(r64, rear, 270.0)).mean() < 0.05
    # Taper narrows the top: seen from the front, the top row of the body is narrower.
    tall = _boxes(((0, 0, 0), (1.0, 0.5, 0.5), (200, 40, 40)))
    tapered = _view(r64, r64.add_mesh(*tall[:2], colors=tall[2], deform={"taper": 0.5}), 0.0, elevation=0.0)
    square = _view(r64, r64.add_mesh(*tall[:2], colors=tall[2]), 0.0, elevation=0.0)

    def top_to_bottom(view):
        rows = np.nonzero((view[..., 3] > 127).any(axis=1))[0]
        width = (view[..., 3] > 127).sum(axis=1)
        return width[rows[1]] / width[rows[-2]]

    assert top_to_bottom(tapered) < 0.8 < top_to_bottom(square)


@pytest.mark.parametrize(
    "deform, match",
    [
        (dict(roof=0.6), r"roof must be within \[-0.5, 0.5\], got 0.6"),
        (dict(front_overhang=-1.0), r"front_overhang must be within \[-0.5, 0.5\], got -1"),
        (dict(taper=float("nan")), r"taper must be within \[-0.5, 0.5\], got nan"),
        (dict(wheelbase="long"), "wheelbase must be a number, got str"),
        (dict(mirror="yes"), "mirror must be True or False"),
        (dict(nose=0.1), r"unknown deform keys \['nose'\]"),
        ((0.1, 0.2), "deform must be a Deformation, a mapping or None, got tuple"),
    ],
)
def test_bad_deformations_are_refused_by_name(r64, deform, match):
    v, f, _ = ASYMMETRIC
    with pytest.raises(ValueError, match=match):
        r64.add_mesh(v, f, deform=deform)


def test_a_bad_deformation_is_refused_before_the_import(r64, tmp_path):
    # A missing file would be a RenderError: the deformation is checked first.
    with pytest.raises(ValueError, match="roof must be within"):
        r64.load(tmp_path / "missing.obj", deform={"roof": 2.0})


def test_the_torcs_cars_deform(r64, torcs_dir):
    for name in TORCS_CARS[:2]:
        car = next((torcs_dir / name).glob("*.acc"))
        ref = r64.load(car, deform=Deformation(front_overhang=0.3, roof=-0.3, taper=0.2, mirror=True))
        views = r64.render_orbits([ref], azimuths=8, elevations=[0, 40])
        assert _inside_unit_sphere(views[0], 64) and (views[..., 3] > 0).any()
        r64.unload(ref)
