"""scripts/make_shapenet_scale.py: heavy ShapeNet-like models made from the TORCS cars."""

from __future__ import annotations

import csv
import importlib.util
import sys

import pytest

from orbitnet.io import find_meshes
from orbitnet.render import Renderer

from conftest import REPO


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("make_shapenet_scale", REPO / "scripts" / "make_shapenet_scale.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop(spec.name, None)


def _make(script, torcs_dir, out, count=2):
    args = ["--cars", str(torcs_dir), "--out", str(out), "--count", str(count)]
    assert script.main(args + ["--min-triangles", "3000", "--max-triangles", "4000", "--seed", "5"]) == 0
    with open(out / "manifest.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_models_are_refined_deterministic_and_in_the_shapenet_layout(script, torcs_dir, tmp_path):
    rows = _make(script, torcs_dir, tmp_path / "a")
    assert len(rows) == 2 and all(3000 <= int(r["triangles"]) <= 4002 for r in rows)
    assert {r["source"] for r in rows} <= {"155-DTM", "acura-nsx-sz", "baja-bug", "car1-trb1"}
    files = find_meshes(tmp_path / "a")
    assert [f.parent.parent.name for f in files] == sorted(r["id"] for r in rows)
    assert all(f.relative_to(tmp_path / "a").parts[0] == "02958343" for f in files)
    again = _make(script, torcs_dir, tmp_path / "b")
    assert again == rows
    for f in files:
        twin = tmp_path / "b" / f.relative_to(tmp_path / "a")
        assert twin.read_bytes() == f.read_bytes()
    r = Renderer(size=32)
    for f, row in zip(files, sorted(rows, key=lambda r: r["id"])):
        ref = r.load(f)
        assert ref.textures == 1 and ref.triangles >= 0.98 * int(row["triangles"])
        views = r.render_orbits([ref], azimuths=[0.0, 90.0], elevations=[20.0])
        assert (views[..., 3] > 0).mean() > 0.05  # a car, not a speck: the normalisation took it whole


def test_a_longer_set_starts_with_the_shorter_one(script, torcs_dir, tmp_path):
    short = _make(script, torcs_dir, tmp_path / "short", count=1)
    long = _make(script, torcs_dir, tmp_path / "long", count=3)
    assert long[:1] == short and len({r["id"] for r in long}) == 3


def test_the_set_is_kept_out_of_the_repository(script, torcs_dir):
    with pytest.raises(SystemExit):
        script.main(["--cars", str(torcs_dir), "--out", str(REPO / "shapenet-scale"), "--count", "1"])
