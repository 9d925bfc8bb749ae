"""`orbitnet calibrate` and the confidence columns of `orbitnet compare`, `pose` and `eval`."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import torch

from orbitnet.checkpoints import read_file
from orbitnet.cli import main
from orbitnet.model import OrbitNet, OrbitNetConfig

TINY = dict(image_size=32, conv_widths=(4, 8), fc_widths=(16,), id_dim=8)
QUICK = ["--device", "cpu", "--backgrounds", "none", "--elevations", "0", "--views", "4"]


def _meshes(root, names):
    from orbitnet.meshes import procedural_car

    for i, name in enumerate(names):
        (root / name).mkdir(parents=True)
        procedural_car(3 + i).save_ply(root / name / f"{name}.ply")
    return root


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture
def model_file(tmp_path):
    torch.manual_seed(0)
    model = OrbitNet(OrbitNetConfig(**TINY))
    path = tmp_path / "m.pt"
    torch.save(
        {"format": "orbitnet-model/1", "model": model.state_dict(), "model_config": model.config.to_dict()}, path
    )
    return path


@pytest.fixture
def images(tmp_path):
    from orbitnet.imaging import save_image

    folder = tmp_path / "views"
    folder.mkdir()
    rng = np.random.default_rng(0)
    for i in range(3):
        save_image(folder / f"v{i}.png", rng.integers(0, 256, (32, 32, 3), dtype=np.uint8))
    return folder


def test_calibrate_refuses_meshes_of_the_train_and_test_families(tmp_path, model_file, capsys):
    for name, family in (("car1-trb1", "torcs/car1-trb, train"), ("beetle", "metadrive/beetle, test")):
        root = _meshes(tmp_path / name, ["p406", name])
        argv = ["calibrate", str(model_file), "--meshes", str(root), "-o", str(tmp_path / "o.pt"), *QUICK]
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "calibration uses only meshes of the val families of cars-v1" in err and f"({family})" in err
        assert not (tmp_path / "o.pt").exists()


def test_a_calibrated_model_s_confidence_in_compare_pose_and_eval(tmp_path, model_file, images, capsys):
    root = _meshes(tmp_path / "val", ["p406", "fox_wrc"])
    out = tmp_path / "calibrated.pt"
    assert main(["calibrate", str(model_file), "--meshes", str(root), "-o", str(out), "--bins", "4", *QUICK]) == 0
    printed = capsys.readouterr().out
    assert "relative: 12 estimates" in printed and "risk-coverage (fourier)" in printed
    assert f"calibrated model -> {out}" in printed and read_file(out)["calibration"]["views"] == 4

    a, views = str(images / "v0.png"), str(images)
    assert (
        main(["compare", a, views, "--checkpoint", str(out), "--device", "cpu", "--csv", str(tmp_path / "c.csv")]) == 0
    )
    assert "conf  P(flip)" in capsys.readouterr().out
    rows = _rows(tmp_path / "c.csv")
    assert len(rows) == 3 and all(0 <= float(r["confidence"]) <= 1 and r["likely_flip"] in "01" for r in rows)
    assert main(["compare", a, str(images / "v1.png"), "--checkpoint", str(out), "--device", "cpu"]) == 0
    assert "confidence: P(error <= 15°)" in capsys.readouterr().out
    assert main(["pose", views, "--checkpoint", str(out), "--device", "cpu", "--csv", str(tmp_path / "p.csv")]) == 0
    assert all(0 <= float(r["p_flip"]) <= 1 for r in _rows(tmp_path / "p.csv"))

    report, table = tmp_path / "e.json", tmp_path / "e.csv"
    argv = ["eval", "--meshes", str(root), "--checkpoint", str(out), *QUICK, "--json", str(report), "--csv", str(table)]
    assert main([*argv, "--plots", str(tmp_path / "plots")]) == 0
    assert "risk-coverage (fourier)" in capsys.readouterr().out and (tmp_path / "plots" / "risk_coverage.png").is_file()
    doc = json.loads(report.read_text())["confidence"]
    assert doc["calibrated"] and doc["calibration"]["split"]["name"] == "cars-v1"
    assert [r["coverage"] for r in doc["risk_coverage"]["absolute"]["fourier"]] == [0.5, 0.8, 1.0]
    estimates = _rows(table)
    assert len(estimates) == 8 + 12 and {r["task"] for r in estimates} == {"absolute", "relative"}
    assert all(0 <= float(r["confidence"]) <= 1 for r in estimates)


def test_without_a_calibration_the_confidence_is_unavailable_and_said_so(tmp_path, model_file, images, capsys):
    a = str(images / "v0.png")
    argv = [
        "compare",
        a,
        str(images),
        "--checkpoint",
        str(model_file),
        "--device",
        "cpu",
        "--csv",
        str(tmp_path / "c.csv"),
    ]
    assert main(argv) == 0
    assert "confidence unavailable: the model carries no calibration" in capsys.readouterr().err
    rows = _rows(tmp_path / "c.csv")
    assert all(r["confidence"] == "" and r["p_flip"] == "" and r["likely_flip"] == "" for r in rows)
    root = _meshes(tmp_path / "val", ["p406"])
    report, table = tmp_path / "e.json", tmp_path / "e.csv"
    argv = ["eval", "--meshes", str(root), "--checkpoint", str(model_file), *QUICK, "--json", str(report)]
    assert main([*argv, "--csv", str(table)]) == 0
    assert "ranked by the UNCALIBRATED score" in capsys.readouterr().out
    doc = json.loads(report.read_text())["confidence"]
    assert doc["calibrated"] is False and doc["risk_coverage"]["relative"]["fourier"][-1]["n"] == 6
    assert all(r["confidence"] == "" and r["score"] for r in _rows(table))
