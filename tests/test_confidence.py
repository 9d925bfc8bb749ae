"""The confidence of pose estimates: score, isotonic maps, calibrations and risk-coverage (orbitnet.confidence)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from orbitnet.confidence import (
    CALIBRATION_FORMAT,
    Calibration,
    confidence_score,
    fit_calibration,
    fit_isotonic,
    isotonic_predict,
    reliability,
    risk_coverage,
    uncalibrated,
    weights_sha256,
)
from orbitnet.metric import compare_orbits
from orbitnet.orbit import orbit


def _synthetic(n=4000, seed=0):
    """Scores and errors where a higher score makes an accurate estimate likelier (a logistic truth)."""
    rng = np.random.default_rng(seed)
    score = rng.normal(-1.0, 1.0, n)
    p_true = 1.0 / (1.0 + np.exp(-2.0 * (score + 0.5)))
    accurate = rng.random(n) < p_true
    err = np.where(accurate, rng.uniform(0, 15, n), rng.uniform(15.5, 180, n))
    return score, err, p_true


def test_the_score_is_the_log_product_of_the_pose_unit_norms():
    f1 = torch.tensor([[0.6, 0.0], [0.0, 0.2], [0.0, 0.0]], dtype=torch.float64)
    f2 = torch.tensor([[0.0, 0.5], [0.3, 0.4], [0.7, 0.0]], dtype=torch.float64)
    c = compare_orbits(orbit(f1, 36), orbit(f2, 36))
    s = confidence_score(c.amplitude, c.K)
    assert s[:2] == pytest.approx(np.log([0.6 * 0.5, 0.2 * 0.5]), abs=1e-9)
    assert s[2] == pytest.approx(np.log(1e-12))  # a latent pose at the origin: the floor, not -inf


@pytest.mark.parametrize("increasing", [True, False])
def test_an_isotonic_fit_is_monotone_and_bounded(increasing):
    score, err, _ = _synthetic()
    y = err <= 15.0 if increasing else err > 15.0
    curve = fit_isotonic(score, y, increasing=increasing, bins=15)
    assert len(curve["x"]) <= 15 and all(b > a for a, b in zip(curve["x"], curve["x"][1:]))
    grid = np.linspace(-8, 6, 500)
    p = isotonic_predict(curve, grid)
    step = np.diff(p)
    assert np.all(step >= -1e-12) if increasing else np.all(step <= 1e-12)
    assert np.all((p > 0) & (p < 1))  # smoothed: never a certainty
    assert p[0] != p[-1]  # the map does depend on the score
    # beyond the knots it is constant, not extrapolated
    assert isotonic_predict(curve, [-100.0])[0] == pytest.approx(curve["y"][0])


def test_an_isotonic_fit_pools_adjacent_violators():
    # four bins of one sample each with frequencies 0, 1, 0, 1: the middle pair is pooled
    curve = fit_isotonic([0.0, 1.0, 2.0, 3.0], [0, 1, 0, 1], bins=4)
    assert curve["y"][1] == curve["y"][2] and curve["y"][0] < curve["y"][1] < curve["y"][3]
    with pytest.raises(ValueError, match="outcome must be booleans"):
        fit_isotonic([0.0, 1.0], [0.5, 1.0])
    with pytest.raises(ValueError, match="score must be finite"):
        fit_isotonic([0.0, np.inf], [0, 1])
    with pytest.raises(ValueError, match="one length"):
        fit_isotonic([0.0, 1.0], [0])


def test_a_calibration_is_calibrated_on_its_data_and_round_trips_as_plain_data():
    score, err, p_true = _synthetic(8000)
    cal = fit_calibration({"relative": {"score": score, "error": err}}, bins=20, split={"name": "s", "sha256": "x"})
    conf = cal.predict(score, "relative")
    assert conf.calibrated and conf.task == "relative"
    assert abs(conf.confidence.mean() - (err <= 15).mean()) < 0.01
    assert np.abs(conf.confidence - p_true).mean() < 0.05  # near the truth it was drawn from
    for row in cal.maps["relative"]["reliability"]:
        assert abs(row["predicted"] - row["observed"]) < 0.08
    d = cal.to_dict()
    assert d["format"] == CALIBRATION_FORMAT and d["split"] == {"name": "s", "sha256": "x"}
    blob = repr(d)  # only plain values: no numpy scalars or arrays that weights_only would refuse
    assert "array" not in blob and "float64" not in blob
    back = Calibration.from_dict(d)
    assert np.array_equal(back.predict(score, "relative").confidence, conf.confidence)
    with pytest.raises(ValueError, match="no map for task 'absolute'"):
        back.predict(score, "absolute")


def test_a_likely_flip_is_a_flip_at_least_as_likely_as_an_accurate_estimate():
    cal = Calibration(
        {
            "absolute": {
                "accurate": {"x": [0.0, 1.0], "y": [0.05, 0.6]},
                "flip": {"x": [0.0, 1.0], "y": [0.2, 0.1]},
            }
        }
    )
    conf = cal.predict([-1.0, 0.5, 1.0], "absolute")
    assert conf.likely_flip.tolist() == [True, False, False]
    assert conf.single().likely_flip is True and isinstance(conf.single().confidence, float)


def test_malformed_calibrations_are_refused():
    with pytest.raises(ValueError, match="not an orbitnet calibration"):
        Calibration.from_dict({"maps": {}})
    bad = {"format": CALIBRATION_FORMAT, "maps": {"relative": {"accurate": {"x": [1, 0], "y": [0, 1]}, "flip": {}}}}
    with pytest.raises(ValueError, match=r"maps\['relative'\]\['accurate'\]: 'x' must increase"):
        Calibration.from_dict(bad, where="m.pt")
    with pytest.raises(ValueError, match="task must be one of"):
        uncalibrated([0.0], "sideways")


def test_uncalibrated_confidence_is_nan_with_the_score():
    conf = uncalibrated([0.5, -2.0], "relative")
    assert not conf.calibrated and np.isnan(conf.confidence).all() and np.isnan(conf.p_flip).all()
    assert conf.score.tolist() == [0.5, -2.0] and not conf.likely_flip.any()


def test_risk_coverage_on_hand_made_estimates():
    true = np.zeros(10)
    # the 5 most confident: 3 exact, one 8 deg off, one flipped; the 5 others all 90 deg off
    pred = np.array([0, 0, 0, 8, 180, 90, 90, 90, 90, 90], np.float64)
    rank = np.arange(10, 0, -1, dtype=np.float64)
    rows = risk_coverage(pred, true, rank, (0.5, 0.8, 1.0), confidence=rank / 10)
    assert [r["n"] for r in rows] == [5, 8, 10]
    assert rows[0]["accuracy_36"] == pytest.approx(0.6) and rows[0]["within_5"] == pytest.approx(0.6)
    assert rows[0]["opposite"] == pytest.approx(0.2) and rows[0]["min_confidence"] == pytest.approx(0.6)
    assert rows[2]["accuracy_36"] == pytest.approx(0.3) and rows[2]["opposite"] == pytest.approx(0.1)
    # the ranking, not the input order, decides who is kept
    shuffled = np.random.default_rng(0).permutation(10)
    assert risk_coverage(pred[shuffled], true[shuffled], rank[shuffled])[0] == {
        k: v for k, v in rows[0].items() if k != "min_confidence"
    }
    with pytest.raises(ValueError, match=r"coverages must lie in \(0, 1\]"):
        risk_coverage(pred, true, rank, (0.0,))


def test_reliability_bins_predicted_against_observed():
    rows = reliability([0.1, 0.1, 0.9, 0.9], [0, 0, 1, 1], bins=2)
    assert rows == [{"n": 2, "predicted": 0.1, "observed": 0.0}, {"n": 2, "predicted": 0.9, "observed": 1.0}]


def test_weights_digest_sees_any_change_of_a_weight():
    from orbitnet.model import OrbitNet, OrbitNetConfig

    torch.manual_seed(0)
    model = OrbitNet(OrbitNetConfig(image_size=32, conv_widths=(4, 8), fc_widths=(16,), id_dim=8))
    state = model.state_dict()
    before = weights_sha256(state)
    assert weights_sha256({k: v.clone() for k, v in reversed(list(state.items()))}) == before  # name order
    name = next(k for k, v in state.items() if v.is_floating_point())
    changed = dict(state)
    changed[name] = state[name].clone()
    changed[name].view(-1)[0] += 1e-6
    assert weights_sha256(changed) != before
