"""Pairs of two different cars (LiveOrbitData(cross_pairs=P)): each input at its own azimuth with
its own target orbit, drawn after everything else; and the option through TrainConfig."""

from __future__ import annotations

import os

import pytest
import torch

from orbitnet.train import TrainConfig, make_data

from _plain_car import plain_car_data
from _tiny_data import make_config, tiny_model_config

LABELS = ("theta1", "theta2", "elevation", "steps", "pose_diff")
GRID = dict(batch_size=6, continuous=False, procedural=3, seed=2)  # all 12 views on the K-grid


def _is_view_of(x, orbit) -> bool:
    """Whether image x (3, H, W) is one of the views of orbit (S, 3, H, W)."""
    return any(torch.allclose(x, view, atol=2 / 255) for view in orbit)


def test_the_second_input_is_another_car_with_its_own_orbit():
    same, cross = plain_car_data(**GRID).make_batch(1), plain_car_data(**GRID, cross_pairs=1.0).make_batch(1)
    for name in LABELS:  # drawn last: the labels and the first inputs are the stream's without it
        assert torch.equal(getattr(same, name), getattr(cross, name)), name
    assert torch.equal(same.x1, cross.x1) and torch.equal(same.target1, cross.target1)
    for b in range(6):
        # The second input is view 0 of its own target orbit, as in every pair ...
        torch.testing.assert_close(cross.x2[b], cross.target2[b, 0], atol=1 / 255, rtol=0)
        # ... and, unlike a same-car pair, no view of the first input's orbit.
        assert _is_view_of(same.x2[b], same.target1[b])
        assert not _is_view_of(cross.x2[b], cross.target1[b])


def test_some_pairs_cross_and_the_stream_is_reproducible():
    a, b = plain_car_data(**GRID, cross_pairs=0.5), plain_car_data(**GRID, cross_pairs=0.5)
    batch = a.make_batch(4)
    assert torch.equal(batch.x2, b.make_batch(4).x2)
    crossed = [not _is_view_of(batch.x2[i], batch.target1[i]) for i in range(6)]
    assert any(crossed) and not all(crossed)


def test_bad_cross_pairs_are_refused_by_name(tmp_path):
    with pytest.raises(ValueError, match=r"cross_pairs must be within \[0, 1\], got 1.5"):
        plain_car_data(cross_pairs=1.5)
    with pytest.raises(ValueError, match="cross_pairs needs two meshes or more"):
        plain_car_data(cross_pairs=0.5)  # one car only
    with pytest.raises(ValueError, match=r"cross_pairs must be within \[0, 1\]"):
        TrainConfig(cross_pairs=-0.1)
    with pytest.raises(ValueError, match="needs live rendering"):
        TrainConfig(cross_pairs=0.5, dataset=os.fspath(tmp_path))


def test_the_option_round_trips_and_reaches_the_sampler(tmp_path):
    config = make_config(tmp_path, cross_pairs=0.25)
    assert TrainConfig.from_dict(config.to_dict()) == config
    assert make_data(config, tiny_model_config()).cross_pairs == 0.25
    old = {k: v for k, v in config.to_dict().items() if k != "cross_pairs"}
    assert TrainConfig.from_dict(old).cross_pairs == 0.0  # runs from before the option: same-car pairs
