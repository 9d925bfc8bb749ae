"""The anchor term's schedule (TrainConfig.anchor_schedule): its forms, its errors, the weight in
force each step, its column in metrics.csv, and resume."""

from __future__ import annotations

import itertools
import math
import os

import pytest
import torch

from orbitnet import cli
from orbitnet.train import TrainConfig, Trainer
from orbitnet.train.anchor_schedule import AnchorSchedule

from _tiny_data import B, TinyOrbitData, make_config, make_trainer, params


def test_the_forms_give_their_factors():
    constant = AnchorSchedule.parse("constant")
    assert [constant.factor(s) for s in (0, 10**6)] == [1.0, 1.0]
    until = AnchorSchedule.parse("until:10")
    assert [until.factor(s) for s in (0, 9, 10, 11)] == [1.0, 1.0, 0.0, 0.0]
    linear = AnchorSchedule.parse("linear:10:20")
    assert [linear.factor(s) for s in (9, 10, 15, 19, 20, 30)] == pytest.approx([1, 1, 0.5, 0.1, 0, 0])
    cosine = AnchorSchedule.parse(" cosine:10:20 ")
    assert cosine.factor(15) == pytest.approx(0.5) and cosine.factor(12) == pytest.approx(
        0.5 * (1 + math.cos(0.2 * math.pi))
    )
    assert cosine.factor(12) > linear.factor(12) and cosine.factor(18) < linear.factor(18)  # slow at both ends
    assert AnchorSchedule.parse("linear:5:5") == AnchorSchedule.parse("until:5")


@pytest.mark.parametrize(
    "spec, match",
    [
        ("cosine:10", "anchor_schedule must be constant, linear:START:END, cosine:START:END or until:STEP"),
        ("sigmoid:1:2", "anchor_schedule must be constant"),
        ("until:-3", r"steps as integers >= 0\), got 'until:-3'"),
        ("until:x", "got 'until:x'"),
        ("linear:20:10", "END must be at least START, got 10 < 20"),
    ],
)
def test_bad_schedules_are_refused_by_name(spec, match):
    with pytest.raises(ValueError, match=match):
        AnchorSchedule.parse(spec)
    with pytest.raises(ValueError, match=match):
        TrainConfig(anchor_weight=1.0, anchor_schedule=spec)


def test_the_config_round_trips_and_old_runs_keep_their_anchor(tmp_path):
    config = make_config(tmp_path, anchor_weight=30.0, anchor_schedule="cosine:100:300")
    assert TrainConfig.from_dict(config.to_dict()) == config
    assert [config.anchor_weight_at(s) for s in (0, 99, 200, 300)] == pytest.approx([30, 30, 15, 0])
    old = {k: v for k, v in config.to_dict().items() if k != "anchor_schedule"}
    assert TrainConfig.from_dict(old).anchor_weight_at(10**6) == 30.0  # as every run before schedules
    with pytest.raises(ValueError, match="anchor_schedule 'until:5' has nothing to anneal: anchor_weight is 0"):
        TrainConfig(anchor_schedule="until:5")


def test_the_command_line_names_the_option(tmp_path, capsys):
    code = cli.main(["train", "--anchor-weight", "1", "--anchor-schedule", "cosine:5", "--out", os.fspath(tmp_path)])
    assert (
        code == 2 and "orbitnet: error: --anchor-schedule must be constant, linear:START:END" in capsys.readouterr().err
    )


def test_the_weight_in_force_is_logged_and_the_anchor_still_measured(tmp_path):
    batch = next(iter(TinyOrbitData(batch_size=B)))
    run = make_trainer(
        tmp_path, data=itertools.repeat(batch), steps=6, anchor_weight=2.0, anchor_schedule="linear:2:4", lr=1e-3
    )
    run.fit()
    assert [r["anchor_weight"] for r in run.history] == [2.0, 2.0, 2.0, 1.0, 0.0, 0.0]
    assert all(r["anchor"] > 0 for r in run.history)  # measured after the weight reached 0
    lines = (tmp_path / "metrics.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert header[7:9] == ["anchor", "anchor_weight"]
    assert [line.split(",")[8] for line in lines[1:]] == ["2", "2", "2", "1", "0", "0"]
    # At weight 0 the step is the anchor-free step: the same update as a run without the anchor.
    kw = dict(steps=1, lr=1e-3, seed=3)
    dropped = make_trainer(
        tmp_path / "dropped", data=itertools.repeat(batch), anchor_weight=5.0, anchor_schedule="until:0", **kw
    )
    plain = make_trainer(tmp_path / "plain", data=itertools.repeat(batch), **kw)
    dropped.fit(), plain.fit()
    a, b = params(dropped.model), params(plain.model)
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_scheduled_run_resumes_exactly_and_may_change_its_schedule(tmp_path):
    kw = dict(lr=1e-3, anchor_weight=3.0, anchor_schedule="cosine:1:5")
    straight = make_trainer(tmp_path / "a", steps=6, **kw)
    straight.fit()
    make_trainer(tmp_path / "b", steps=3, **kw).fit()
    resumed = Trainer.from_checkpoint(tmp_path / "b", data=TinyOrbitData(batch_size=B), steps=6)
    assert resumed.config.anchor_schedule == "cosine:1:5"
    resumed.fit()
    a, b = params(straight.model), params(resumed.model)
    assert all(torch.equal(a[k], b[k]) for k in a), "resumed parameters differ"
    assert [r["anchor_weight"] for r in resumed.history] == [r["anchor_weight"] for r in straight.history]
    # An anchored run continued with the anchor dropped from now on.
    later = Trainer.from_checkpoint(
        tmp_path / "b", data=TinyOrbitData(batch_size=B), steps=8, anchor_schedule="until:6"
    )
    later.fit()
    assert [r["anchor_weight"] for r in later.history[-2:]] == [0.0, 0.0]
