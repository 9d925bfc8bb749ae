"""Geometric augmentation in a run: TrainConfig's deform, mirror and deform_variants, on the
command line, in the live sampler, in checkpoints and on resume."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import torch

from orbitnet import cli, meshes
from orbitnet.geometry_aug import GeometryAug
from orbitnet.meshes.files import write_ply
from orbitnet.train import TrainConfig, Trainer, make_data

from _tiny_data import make_config, params, tiny_model_config

GEOMETRY = dict(deform=0.6, mirror=0.5, deform_variants=3)


def _car_folder(tmp_path: Path) -> Path:
    """A folder with one small PLY car (canonical axes): a procedural car with a box on its left side."""
    car, box = meshes.procedural_car(2), meshes.cube()
    fin = box.vertices * np.array([0.6, 0.4, 0.3], np.float32) + np.array([0.3, 0.5, 0.3], np.float32)
    lopsided = meshes.Mesh(
        vertices=np.concatenate([car.vertices, fin]),
        faces=np.concatenate([car.faces, box.faces + len(car.vertices)]),
        name="lopsided",
    )
    folder = tmp_path / "cars"
    folder.mkdir()
    write_ply(lopsided, folder / "lopsided.ply")
    return folder


def test_the_options_are_checked_saved_and_reach_the_sampler(tmp_path):
    config = make_config(tmp_path / "run", meshes=os.fspath(_car_folder(tmp_path)), procedural=0, **GEOMETRY)
    assert TrainConfig.from_dict(config.to_dict()) == config
    source = make_data(config, tiny_model_config())
    assert source.geometry == GeometryAug(0.6, 0.5, 3)
    # Runs from before the fields existed had none of it.
    old = {k: v for k, v in config.to_dict().items() if k not in GEOMETRY}
    restored = TrainConfig.from_dict(old)
    assert (restored.deform, restored.mirror, restored.deform_variants) == (0.0, 0.0, 4)
    assert not make_data(restored, tiny_model_config()).geometry.active
    with pytest.raises(ValueError, match="deform and mirror apply to live rendering"):
        make_config(tmp_path / "run", dataset=os.fspath(tmp_path), mirror=0.5)
    with pytest.raises(ValueError, match="deform_variants must be at least 2 with deform > 0"):
        make_config(tmp_path / "run", deform=0.3, deform_variants=1)
    with pytest.raises(ValueError, match=r"mirror must be within \[0, 1\], got 1.5"):
        make_config(tmp_path / "run", mirror=1.5)


def test_the_command_line_names_the_options(tmp_path, capsys):
    for args, match in (
        (["--deform", "2"], r"--deform must be within [0, 1], got 2.0"),
        (["--mirror", "-1"], r"--mirror must be within [0, 1], got -1.0"),
        (["--deform", "0.5", "--deform-variants", "1"], "--deform-variants must be at least 2 with deform > 0"),
    ):
        code = cli.main(["train", *args, "--out", os.fspath(tmp_path / "x")])
        assert code == 2 and match in capsys.readouterr().err, args


def test_a_run_with_deformed_and_mirrored_cars_resumes_exactly(tmp_path):
    cars = os.fspath(_car_folder(tmp_path))
    kw = dict(meshes=cars, procedural=2, split="none", **GEOMETRY)

    def trainer(out, steps, **over):
        return Trainer(make_config(out, steps=steps, **{**kw, **over}), model_config=tiny_model_config())

    straight = trainer(tmp_path / "a", 4)
    straight.fit()
    trainer(tmp_path / "b", 2).fit()
    resumed = Trainer.from_checkpoint(tmp_path / "b", steps=4)
    assert (resumed.config.deform, resumed.config.mirror, resumed.config.deform_variants) == (0.6, 0.5, 3)
    resumed.fit()
    a, b = params(straight.model), params(resumed.model)
    assert all(torch.equal(a[k], b[k]) for k in a), "resumed parameters differ"
    # The augmentation strengths may change on resume, like --shape-jitter.
    more = Trainer.from_checkpoint(tmp_path / "b", steps=5, mirror=0.0)
    assert more.config.mirror == 0.0 and more.data.geometry.mirror == 0.0
