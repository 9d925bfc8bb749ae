"""--mesh-memory: the byte budget of each rendering process's meshes, a run option."""

from __future__ import annotations

import pytest

from orbitnet.cli import build_parser
from orbitnet.train import TrainConfig, make_data

from _tiny_data import make_config, tiny_model_config


def test_the_budget_reaches_the_live_sampler_in_mib(tmp_path):
    assert TrainConfig().mesh_memory == 1024
    assert make_data(make_config(tmp_path / "run", mesh_memory=64), tiny_model_config()).mesh_memory == 64
    assert make_data(make_config(tmp_path / "run", mesh_memory=0), tiny_model_config()).mesh_memory is None
    with pytest.raises(ValueError, match="mesh_memory must be an integer >= 0"):
        TrainConfig(mesh_memory=-1)


def test_the_command_line_takes_it_and_old_runs_had_none():
    args = build_parser().parse_args(["train", "--mesh-memory", "256", "--out", "run"])
    assert args.mesh_memory == 256
    assert TrainConfig.from_dict({}).mesh_memory == 0  # a run written before the field: no limit
    assert TrainConfig.from_dict({"mesh_memory": 32}).mesh_memory == 32
