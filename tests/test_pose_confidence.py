"""PoseEstimator's confidence: the same estimates with and without it, calibrations read from model files,
models without one, and the calibration shipped in the default model."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from orbitnet.checkpoints import DEFAULT_MODEL, read_file
from orbitnet.confidence import Calibration, Confidence, weights_sha256
from orbitnet.model import OrbitNet, OrbitNetConfig
from orbitnet.pose import PoseEstimator
from orbitnet.splits import load_split

TINY = dict(image_size=32, conv_widths=(4, 8), fc_widths=(16,), id_dim=8)

#: The weights of the shipped model (the fine-tune of 2026-12-16, step 1,000 from step 20,122), as
#: exported from its run: calibrating must not change them.
SHIPPED_WEIGHTS_SHA256 = "f09abda9c101f608dbb6ee805704f974fa589f5c56a5970a3d7142f8c70f6186"


def _model(seed: int = 0) -> OrbitNet:
    torch.manual_seed(seed)
    return OrbitNet(OrbitNetConfig(**TINY))


def _images(n: int = 5, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (n, 32, 32, 3), dtype=np.uint8)


def _calibration(weights: str) -> Calibration:
    curve = {"x": [-6.0, 0.0], "y": [0.1, 0.9]}
    flips = {"x": [-6.0, 0.0], "y": [0.3, 0.05]}
    maps = {task: {"accurate": curve, "flip": flips} for task in ("relative", "absolute")}
    return Calibration(maps, {"weights_sha256": weights})


def test_difference_and_absolute_return_the_same_with_and_without_confidence():
    est = PoseEstimator(_model(), device="cpu")
    a, b = _images(1)[0], _images(4, seed=1)
    for x, y in ((a, b[0]), (a, b), (b, b[::-1].copy())):
        plain = est.difference(x, y)
        d, conf = est.difference(x, y, return_confidence=True)
        assert np.array_equal(np.asarray(d), np.asarray(plain)) and type(d) is type(plain)
        assert isinstance(conf, Confidence) and conf.task == "relative"
        theta = est.absolute(y, reference=(x, 30.0))
        t2, _ = est.absolute(y, reference=(x, 30.0), return_confidence=True)
        assert np.array_equal(np.asarray(t2), np.asarray(theta)) and type(t2) is type(theta)
    assert isinstance(est.confidence(a, b[0]).score, float)  # one pair: floats, as difference gives
    assert est.confidence(a, b).score.shape == (4,)


def test_azimuth_returns_the_same_with_and_without_confidence(renderer):
    est = PoseEstimator(_model(), device="cpu", calibration=_calibration("any"))
    images = _images(3)
    plain = est.azimuth(images, renderer=renderer)
    theta, conf = est.azimuth(images, renderer=renderer, return_confidence=True)
    assert np.array_equal(theta, plain)
    assert conf.task == "absolute" and conf.calibrated and conf.confidence.shape == (3,)
    one, c1 = est.azimuth(images[0], renderer=renderer, return_confidence=True)
    assert one == plain[0] and isinstance(c1.confidence, float)


def test_a_model_without_calibration_gives_nan_probabilities_and_the_score():
    est = PoseEstimator(_model(), device="cpu")
    assert est.calibration is None
    conf = est.confidence(_images(1)[0], _images(1, seed=3)[0])
    assert not conf.calibrated and np.isnan(conf.confidence) and np.isnan(conf.p_flip)
    assert np.isfinite(conf.score) and conf.likely_flip is False


def test_the_confidence_is_the_calibration_of_the_score():
    est = PoseEstimator(_model(), device="cpu", calibration=_calibration("any").to_dict())
    a, b = _images(1)[0], _images(6, seed=2)
    conf = est.confidence(a, b)
    want = np.interp(conf.score, [-6.0, 0.0], [0.1, 0.9])
    assert np.allclose(conf.confidence, want) and np.all((conf.confidence >= 0.1) & (conf.confidence <= 0.9))
    assert np.array_equal(conf.likely_flip, conf.p_flip >= conf.confidence)


def _model_file(path, model, calibration=None):
    state = {"format": "orbitnet-model/1", "model": model.state_dict(), "model_config": model.config.to_dict()}
    if calibration is not None:
        state["calibration"] = calibration.to_dict()
    torch.save(state, path)
    return path


def test_from_checkpoint_reads_the_calibration_of_its_own_weights_only(tmp_path):
    model = _model()
    good = _model_file(tmp_path / "good.pt", model, _calibration(weights_sha256(model.state_dict())))
    assert PoseEstimator.from_checkpoint(good, device="cpu").calibration is not None
    assert PoseEstimator.from_checkpoint(_model_file(tmp_path / "none.pt", model), device="cpu").calibration is None
    other = _model_file(tmp_path / "other.pt", model, _calibration(weights_sha256(_model(1).state_dict())))
    with pytest.warns(RuntimeWarning, match="fitted for other weights"):
        est = PoseEstimator.from_checkpoint(other, device="cpu")
    assert est.calibration is None
    assert PoseEstimator.from_checkpoint(good, device="cpu", calibration=None).calibration is None


def test_the_shipped_model_carries_a_calibration_of_its_unchanged_weights():
    assert DEFAULT_MODEL.stat().st_size < 20 * 2**20
    est = PoseEstimator.from_checkpoint(None, device="cpu")
    assert weights_sha256(est.model.state_dict()) == SHIPPED_WEIGHTS_SHA256
    cal = est.calibration
    assert cal is not None and cal.weights == SHIPPED_WEIGHTS_SHA256
    split = load_split("cars-v1")
    assert cal.provenance["split"] == {"name": "cars-v1", "sha256": split.sha256}
    assert set(cal.provenance["families"]) == {f.name for f in split.families_in("val")}
    assert cal.provenance["backgrounds"].startswith("debian-wallpapers-v1")
    assert set(cal.maps) == {"relative", "absolute"}
    entry = read_file(DEFAULT_MODEL)["calibration"]  # plain data, read with weights_only
    assert entry["format"] == "orbitnet-calibration/1" and entry["date"]
