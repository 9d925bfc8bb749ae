"""Calibrating the confidence on the val families (orbitnet.evaluate.calibration) and the evaluation's
risk-coverage (MeshEvaluation.add_confidence)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from orbitnet.checkpoints import load_model, read_file, save_checkpoint_atomic
from orbitnet.confidence import COVERAGES, Calibration, weights_sha256
from orbitnet.evaluate import evaluate_meshes
from orbitnet.evaluate.calibration import calibrate_meshes, check_val_meshes, write_calibrated_model
from orbitnet.pose import PoseEstimator
from orbitnet.splits import load_split

from _evaluation_data import tiny_estimator


def write_meshes(root, names):
    """Procedural cars laid out as `orbitnet data` writes them: ROOT/<name>/<name>.ply."""
    from orbitnet.meshes import procedural_car

    for i, name in enumerate(names):
        (root / name).mkdir(parents=True)
        procedural_car(3 + i).save_ply(root / name / f"{name}.ply")
    return root


def model_file(path, est: PoseEstimator):
    model = est.model
    state = {"format": "orbitnet-model/1", "model": model.state_dict(), "model_config": model.config.to_dict()}
    torch.save({**state, "step": 3, "note": "tiny"}, path)
    return path


def test_only_meshes_of_the_val_families_are_accepted(tmp_path):
    split = load_split("cars-v1")
    root = write_meshes(tmp_path / "m", ["p406", "fox_wrc", "car1-trb1", "mystery"])
    ok = check_val_meshes([root / "p406" / "p406.ply", root / "fox_wrc" / "fox_wrc.ply"], split)
    assert ok == ["torcs/p406", "trigger/fox_wrc"]
    with pytest.raises(ValueError, match=r"car1-trb1\.ply \(torcs/car1-trb, train\)"):
        check_val_meshes([root / "p406" / "p406.ply", root / "car1-trb1" / "car1-trb1.ply"], split)
    with pytest.raises(ValueError, match=r"mystery\.ply \(no family of cars-v1\)"):
        check_val_meshes([root / "mystery" / "mystery.ply"], split)
    test_mesh = tmp_path / "t" / "metadrive-ferra" / "ferra.glb"
    with pytest.raises(ValueError, match=r"only meshes of the val families.*metadrive/ferra, test"):
        check_val_meshes([test_mesh], split)


def test_calibrate_fits_both_tasks_and_stores_them_beside_the_unchanged_weights(tmp_path, renderer):
    est = tiny_estimator()
    root = write_meshes(tmp_path / "val", ["p406", "fox_wrc"])
    cal, result = calibrate_meshes(est, root, elevations=[0.0], views=4, bins=4, renderer=renderer)
    assert set(cal.maps) == {"relative", "absolute"}
    assert cal.maps["relative"]["n"] == 2 * 6 and cal.maps["absolute"]["n"] == 2 * 4
    p = cal.provenance
    assert sorted(p["meshes"]) == ["torcs/p406", "trigger/fox_wrc"] and p["families"] == ["torcs/p406", "trigger/fox"]
    assert p["split"]["sha256"] == load_split("cars-v1").sha256 and p["backgrounds"] == "black"
    assert p["weights_sha256"] == weights_sha256(est.model.state_dict()) and p["date"].endswith("UTC")
    assert result.confidence["calibrated"] and np.all(np.isfinite(result.relative["confidence"]))
    # stored in a copy of the model file: every other entry and every weight as they were
    src = model_file(tmp_path / "m.pt", est)
    out = write_calibrated_model(src, cal, tmp_path / "calibrated.pt")
    before, after = read_file(src), read_file(out)
    assert set(after) == set(before) | {"calibration"}
    assert all(torch.equal(before["model"][k], after["model"][k]) for k in before["model"])
    assert after["step"] == 3 and after["note"] == "tiny"
    assert weights_sha256(load_model(out, "cpu").state_dict()) == cal.weights
    loaded = PoseEstimator.from_checkpoint(out, device="cpu").calibration
    assert (
        isinstance(loaded, Calibration)
        and loaded.maps["absolute"]["accurate"]["x"] == cal.maps["absolute"]["accurate"]["x"]
    )


def test_write_calibrated_model_refuses_other_weights_and_training_checkpoints(tmp_path):
    est = tiny_estimator()
    src = model_file(tmp_path / "m.pt", est)
    other = Calibration({"relative": {"accurate": {"x": [0.0], "y": [0.5]}, "flip": {"x": [0.0], "y": [0.1]}}})
    with pytest.raises(ValueError, match="fitted for other weights"):
        write_calibrated_model(src, other, tmp_path / "o.pt")
    ckpt = save_checkpoint_atomic({"format": "orbitnet-train-checkpoint/1", "model": {}}, tmp_path / "last.pt")
    with pytest.raises(ValueError, match="not a model file.*orbitnet export"):
        write_calibrated_model(ckpt, other, tmp_path / "o.pt")


def test_an_evaluation_reports_risk_coverage_with_or_without_a_calibration(renderer):
    from orbitnet.meshes import procedural_cars

    est = tiny_estimator()
    res = evaluate_meshes(est, procedural_cars(2, seed=5), elevations=[0.0], renderer=renderer, views=4)
    conf = res.confidence
    assert conf["calibrated"] is False
    for task, n in (("absolute", 8), ("relative", 12)):
        rows = conf["risk_coverage"][task]["fourier"]
        assert [r["coverage"] for r in rows] == list(COVERAGES) and rows[-1]["n"] == n
        assert rows[-1]["accuracy_36"] == pytest.approx(res.reports[task]["fourier"]["accuracy_36"])
        assert rows[-1]["opposite"] == pytest.approx(res.reports[task]["fourier"]["opposite"])
        assert np.isnan(res.__dict__[task]["confidence"]).all()
    assert "UNCALIBRATED score" in res.table()
    doc = json.loads(json.dumps(res.to_json()))
    assert doc["confidence"]["risk_coverage"]["relative"]["bin"][0]["n"] == 6
