"""Provenance of a model (what it was trained on) and its model card (``orbitnet card``)."""

from __future__ import annotations

import hashlib
import os

import numpy as np
import pytest
from PIL import Image

from orbitnet import cli
from orbitnet.checkpoints import read_file
from orbitnet.model_card import git_commit, model_card, training_provenance
from orbitnet.splits import load_split

from _tiny_data import make_trainer

_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"


def _car_folder(root, names):
    """Tiny meshes laid out as `orbitnet data torcs|trigger DIR` writes them: DIR/<car>/<car>.obj."""
    for name in names:
        (root / name).mkdir(parents=True)
        (root / name / f"{name}.obj").write_text(_OBJ + f"# {name}\n")
    return root


def _photos(root, n=3):
    root.mkdir()
    rng = np.random.default_rng(0)
    for i in range(n):
        Image.fromarray(rng.integers(0, 255, (8, 8, 3), dtype=np.uint8)).save(root / f"p{i}.png")
    (root / "SOURCES.md").write_text("# test-pool-v1\n\nthree photographs\n")
    return root


def test_provenance_names_every_mesh_with_its_hash_family_and_licence(tmp_path):
    meshes = _car_folder(tmp_path / "cars", ["car1-trb1", "cordo_wrc", "mystery"])
    p = training_provenance({"meshes": os.fspath(meshes), "procedural": 8, "procedural_version": 2})
    files = {f["path"]: f for f in p["meshes"]["files"]}
    assert sorted(files) == ["car1-trb1/car1-trb1.obj", "cordo_wrc/cordo_wrc.obj", "mystery/mystery.obj"]
    data = (meshes / "cordo_wrc" / "cordo_wrc.obj").read_bytes()
    assert files["cordo_wrc/cordo_wrc.obj"]["sha256"] == hashlib.sha256(data).hexdigest()
    assert files["car1-trb1/car1-trb1.obj"]["family"] == "torcs/car1-trb"
    assert files["car1-trb1/car1-trb1.obj"]["licence"] == "GPL-2+ / Free Art License"
    assert files["cordo_wrc/cordo_wrc.obj"]["family"] == "trigger/cordo"
    assert files["cordo_wrc/cordo_wrc.obj"]["licence"] == "GPL-2+"
    assert files["mystery/mystery.obj"]["family"] is None and files["mystery/mystery.obj"]["licence"] is None
    assert p["meshes"]["families"] == ["torcs/car1-trb", "trigger/cordo"]
    assert p["procedural"] == {"count": 8, "version": 2}
    assert p["split"] == {"name": "cars-v1", "sha256": load_split("cars-v1").sha256}
    assert p["backgrounds"]["folder"] is None and "scikit-image" in p["backgrounds"]["pool"]


def test_provenance_of_old_configs_and_moved_folders(tmp_path):
    p = training_provenance({"meshes": None})  # a run before these fields: procedural cars only
    assert p["meshes"] is None and p["procedural"] == {"count": 256, "version": 1}
    gone = training_provenance({"meshes": os.fspath(tmp_path / "gone"), "backgrounds": os.fspath(tmp_path / "nope")})
    assert gone["meshes"]["missing"] and gone["meshes"]["files"] == []
    assert gone["backgrounds"]["missing"]
    assert training_provenance({"split": "none"})["split"] is None


def test_background_digest_follows_the_photographs(tmp_path):
    pool = _photos(tmp_path / "bg")
    a = training_provenance({"backgrounds": os.fspath(pool)})["backgrounds"]
    assert a["pool"] == "test-pool-v1" and a["photos"] == 3
    Image.fromarray(np.zeros((8, 8, 3), np.uint8)).save(pool / "p1.png")
    b = training_provenance({"backgrounds": os.fspath(pool)})["backgrounds"]
    assert b["photos"] == 3 and b["sha256"] != a["sha256"]


def test_git_commit_outside_a_checkout_is_none(tmp_path):
    assert git_commit(tmp_path) is None


def test_export_stores_provenance_and_card_lists_it(tmp_path, capsys):
    make_trainer(tmp_path / "run", steps=2).fit()
    card = tmp_path / "card.md"
    args = ["export", os.fspath(tmp_path / "run"), "-o", os.fspath(tmp_path / "m.pt"), "--card", os.fspath(card)]
    assert cli.main(args) == 0
    state = read_file(tmp_path / "m.pt")  # data only: read with weights_only
    assert state["provenance"]["split"]["name"] == "cars-v1"
    assert state["provenance"]["code"]["orbitnet_version"] == state["orbitnet_version"]
    text = card.read_text()
    assert text.startswith("# Model card: m.pt") and "cars-v1" in text and "trained 2 steps" in text
    assert "Not calibrated" in text  # `orbitnet calibrate` adds the confidence section
    capsys.readouterr()
    assert cli.main(["card", os.fspath(tmp_path / "m.pt")]) == 0
    assert capsys.readouterr().out == text


def test_card_of_a_model_without_provenance_says_so(tmp_path):
    make_trainer(tmp_path / "run", steps=1).fit()
    from orbitnet.checkpoints import export_model

    state = read_file(export_model(tmp_path / "run", tmp_path / "m.pt", provenance=False))
    assert "provenance" not in state
    assert "exported before provenance was recorded" in model_card(state)


def test_card_command_names_a_missing_file(tmp_path):
    with pytest.raises(SystemExit, match="no such model file"):
        cli.main(["card", os.fspath(tmp_path / "nothing.pt")])


def test_eval_reports_carry_the_model_provenance(tmp_path):
    from orbitnet.evaluate.provenance import model_provenance

    make_trainer(tmp_path / "run", steps=1).fit()
    cli.main(["export", os.fspath(tmp_path / "run"), "-o", os.fspath(tmp_path / "m.pt")])
    record = model_provenance(tmp_path / "m.pt")
    assert record["provenance"] == read_file(tmp_path / "m.pt")["provenance"]
    assert record["provenance"]["split"]["name"] == "cars-v1"


def test_provenance_of_a_static_dataset_run_counts_no_procedural_cars(tmp_path):
    p = training_provenance({"dataset": os.fspath(tmp_path), "meshes": None, "procedural": None})
    assert p["procedural"]["count"] == 0 and p["meshes"] is None
