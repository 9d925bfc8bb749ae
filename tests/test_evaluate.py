"""Error metrics, the mesh protocol, the EPFL and PASCAL3D+ readers and plots."""
from __future__ import annotations

import json
import struct

import numpy as np
import pytest
import torch

from orbitnet.datasets import EPFLCars, EPFLSequence, Pascal3DCars, average_viewpoint_precision, crop_to_square
from orbitnet.evaluate import (REPORT_KEYS, angular_error, bin_accuracy, bin_index, evaluate_meshes,
                               evaluate_orbits, format_reports, pose_report)
from orbitnet.model import OrbitNet, OrbitNetConfig, orbit
from orbitnet.pose import PoseEstimator, wrap_degrees

TINY = dict(image_size=32, conv_widths=(4, 8), fc_widths=(16,), id_dim=8)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def tiny_estimator(seed: int = 0) -> PoseEstimator:
    torch.manual_seed(seed)
    return PoseEstimator(OrbitNet(OrbitNetConfig(**TINY)))


def png_size(path) -> tuple:
    with open(path, "rb") as f:
        data = f.read(24)
    assert data[:8] == PNG_MAGIC, f"{path} is not a PNG"
    return struct.unpack(">II", data[16:24])  # IHDR width, height


def latent(theta_deg, radius: float = 0.8) -> torch.Tensor:
    """Ideal latent poses f_pose(theta) = radius (cos, sin)(theta + 17 deg): (N, 2) float64."""
    t = np.deg2rad(np.asarray(theta_deg, np.float64) + 17.0)
    return torch.from_numpy(radius * np.stack([np.cos(t), np.sin(t)], 1))


# ---- metrics -------------------------------------------------------------------------------------

def test_angular_error_and_bins():
    np.testing.assert_allclose(angular_error([350, 10, 180, -170], [10, 350, 0, 170]), [20, 20, 180, 20])
    # 36 bins centred on multiples of 10: bin 0 is [-5, 5).
    assert bin_index([-5.0, 4.999, 5.0, 354.999, 355.0, 360.0], 36).tolist() == [0, 0, 1, 35, 0, 0]
    # 24 bins centred on multiples of 15 (PASCAL3D+'s find_interval).
    assert bin_index([7.4999, 7.5, 352.5, 180.0], 24).tolist() == [0, 1, 0, 12]
    assert bin_accuracy([0, 12, 359], [4, 14, 1], 36) == pytest.approx(1.0)
    assert bin_accuracy([0, 12], [4, 16], 36) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="bins must be a positive integer"):
        bin_index([0.0], 0)


def test_pose_report_hand_made():
    pred = [0.0, 10.0, 20.0, 180.0, 350.0]
    r = pose_report(pred, [0.0] * 5)  # errors 0, 10, 20, 180, 10
    assert list(r) == list(REPORT_KEYS)
    assert r["n"] == 5
    assert r["accuracy_36"] == pytest.approx(0.2) and r["within_5"] == pytest.approx(0.2)
    assert r["accuracy_24"] == pytest.approx(0.2)  # 350 lies in bin 23 of 24 ([337.5, 352.5))
    assert r["within_30"] == pytest.approx(0.8)
    assert r["median_error"] == pytest.approx(10.0) and r["mean_error"] == pytest.approx(44.0)
    assert (r["accurate"], r["nearby"], r["other"], r["opposite"]) == pytest.approx((0.6, 0.2, 0.0, 0.2))
    # The modes partition the errors; bounds as the paper: nearby 15 <= err <= 30, opposite > 165.
    edges = pose_report([15.0, 30.0, 30.01, 165.0, 165.01], [0.0] * 5)
    assert (edges["nearby"], edges["other"], edges["opposite"]) == pytest.approx((0.4, 0.4, 0.2))
    json.dumps(r)
    with pytest.raises(ValueError, match="same length"):
        pose_report([1.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="no estimates"):
        pose_report([], [])
    with pytest.raises(ValueError, match="finite"):
        pose_report([float("nan")], [0.0])


def test_format_reports_table():
    r = pose_report([0.0, 90.0], [0.0, 0.0])
    text = format_reports({"relative": {"bin": r, "fourier": r}, "absolute": {"bin": r}})
    lines = text.splitlines()
    assert "acc-36" in lines[0] and "opposite" in lines[0]
    assert [ln.split()[0] for ln in lines[2:]] == ["relative/bin", "relative/fourier", "absolute/bin"]
    assert "50.0%" in lines[2] and "45.00" in lines[2]  # accuracy 1/2, mean error 45
    with pytest.raises(ValueError, match="no reports"):
        format_reports({})


# ---- evaluation of orbits with known azimuths -------------------------------------------------------

def test_evaluate_orbits_ideal_orbits_are_exact():
    rng = np.random.default_rng(0)
    az = rng.uniform(0, 360, size=12)
    groups = np.repeat([0, 1], 6)
    X = orbit(latent(az), 36)
    ref = orbit(latent([30.0]), 36)
    out = evaluate_orbits(X, az, groups, reference_orbits=ref, reference_azimuths=[30.0])
    rel, ab = out["relative"], out["absolute"]
    assert rel["true"].size == 2 * 15  # pairs i < j within each group
    i, j = rel["index"].T
    assert np.all(groups[i] == groups[j]) and np.all(i < j)
    np.testing.assert_allclose(rel["true"], wrap_degrees(az[j] - az[i]))
    np.testing.assert_allclose(angular_error(rel["fourier"], rel["true"]), 0.0, atol=1e-6)
    assert rel["reports"]["fourier"]["within_5"] == 1.0 and rel["reports"]["fourier"]["median_error"] < 1e-6
    assert np.all(angular_error(rel["bin"], rel["true"]) <= 5.0 + 1e-9)
    assert rel["reports"]["bin"]["within_5"] == 1.0
    np.testing.assert_allclose(angular_error(ab["fourier"], az), 0.0, atol=1e-6)
    assert ab["reports"]["parabolic"]["accuracy_36"] == pytest.approx(
        bin_accuracy(ab["parabolic"], az, 36))


def test_evaluate_orbits_counts_opposite_errors_and_limits_pairs():
    az = np.arange(8) * 45.0
    f = latent(az)
    f[1::2] = -f[1::2]  # every other view confused front/back: f_pose turned by 180 degrees
    out = evaluate_orbits(orbit(f, 36), az, np.zeros(8), reference_orbits=orbit(latent([0.0]), 36))
    assert out["absolute"]["reports"]["fourier"]["opposite"] == pytest.approx(0.5)
    assert out["relative"]["reports"]["fourier"]["opposite"] == pytest.approx(16 / 28)  # mixed pairs
    few = evaluate_orbits(orbit(f, 36), az, np.zeros(8), pairs=5, rng=np.random.default_rng(1))
    assert few["relative"]["true"].size == 5 and "absolute" not in few
    with pytest.raises(ValueError, match="nothing to evaluate"):
        evaluate_orbits(orbit(f, 36), az)
    with pytest.raises(ValueError, match="every group holds a single view"):
        evaluate_orbits(orbit(f, 36), az, np.arange(8))
    with pytest.raises(ValueError, match=r"orbits must be \(V, K, 2\)"):
        evaluate_orbits(orbit(f, 36), az[:3], np.zeros(3))


# ---- the rendered-mesh protocol -----------------------------------------------------------------------

@pytest.fixture(scope="module")
def renderer32():
    from orbitnet.render import Renderer

    return Renderer(size=32)


def test_evaluate_meshes_mechanics(renderer32):
    from orbitnet.data import BackgroundPool
    from orbitnet.meshes import procedural_cars

    est = tiny_estimator()
    cars = procedural_cars(2, seed=11)
    res = evaluate_meshes(est, cars, elevations=[0, 20], backgrounds=BackgroundPool(), renderer=renderer32,
                          views=4, seed=3)
    assert set(res.reports) == {"relative", "absolute"}
    for task, n in (("relative", 2 * 2 * 6), ("absolute", 2 * 2 * 4)):
        assert set(res.reports[task]) == {"bin", "fourier", "parabolic"}
        assert all(r["n"] == n for r in res.reports[task].values())
    rel = res.relative
    assert rel["true"].shape == rel["fourier"].shape == rel["mesh"].shape == (24,)
    assert np.all((rel["true"] > -180) & (rel["true"] <= 180))
    assert set(rel["elevation"].tolist()) == {0.0, 20.0}
    assert np.all((res.absolute["fourier"] >= 0) & (res.absolute["fourier"] < 360))
    assert res.views["images"].shape == (4, 32, 32, 3) and res.views["f_pose"].shape == (4, 2)
    assert res.views["elevation"] == 20.0
    doc = json.loads(json.dumps(res.to_json()))
    assert doc["protocol"]["relative_pairs"] == 24 and doc["protocol"]["backgrounds"] == "scikit-image photographs"
    assert "relative/fourier" in res.table()
    # Per mesh: counts add up, and the aggregate accuracy is the count-weighted mean of the meshes'.
    per = res.per_mesh()
    assert list(per) == [c.name for c in cars] and doc["per_mesh"].keys() == per.keys()
    for task, n in (("relative", 12), ("absolute", 8)):
        assert [per[c.name][task]["n"] for c in cars] == [n, n]
        for key in ("accuracy_36", "within_30", "opposite"):
            mean = np.mean([per[c.name][task][key] for c in cars])
            assert mean == pytest.approx(res.reports[task]["fourier"][key])
    table = res.per_mesh_table()
    assert table.splitlines()[0].startswith("relative (fourier), mesh")
    assert all(c.name in table for c in cars)
    with pytest.raises(ValueError, match="estimate must be one of"):
        res.per_mesh("median")
    # Meshes of one name stay apart; file names shorten to their shortest unique tail.
    from dataclasses import replace

    twins = evaluate_meshes(est, [replace(c, name="car") for c in cars], elevations=[0], renderer=renderer32,
                            views=3, seed=3)
    assert list(twins.per_mesh()) == ["car", "car #1"]
    from orbitnet.evaluate import _short_labels

    shapenet = [f"/s/02958343/{i}/models/model_normalized.obj" for i in ("a1", "b2")]
    assert list(_short_labels(shapenet + ["/t/155-DTM/155-DTM.acc"]).values()) == [
        "a1/models/model_normalized", "b2/models/model_normalized", "155-DTM"]
    # Same seed, same azimuths and estimates.
    again = evaluate_meshes(est, cars, elevations=[0, 20], backgrounds=BackgroundPool(), renderer=renderer32,
                            views=4, seed=3)
    np.testing.assert_array_equal(again.relative["true"], rel["true"])


def test_evaluate_meshes_skips_bad_meshes_and_checks_arguments(renderer32, tmp_path):
    from orbitnet.meshes import procedural_car

    est = tiny_estimator()
    bad = tmp_path / "broken.obj"
    bad.write_text("this is not an obj file\n")
    with pytest.warns(RuntimeWarning, match="skipping mesh .*broken.obj"):
        res = evaluate_meshes(est, [bad, procedural_car(1)], elevations=[10], renderer=renderer32, views=3,
                              continuous=False)
    assert res.protocol["meshes"] == ["car_1"]
    steps = np.diff(np.sort(res.absolute["true"]))
    np.testing.assert_allclose(steps, 120.0, atol=1e-6)  # the grid variant: 360 / views apart
    from orbitnet.render import Renderer

    with pytest.raises(ValueError, match="views must be an integer >= 2"):
        evaluate_meshes(est, [procedural_car(1)], renderer=renderer32, views=1)
    with pytest.raises(ValueError, match=r"elevations must be a non-empty list within \[-90, 90\]"):
        evaluate_meshes(est, [procedural_car(1)], elevations=[120], renderer=renderer32)
    with pytest.raises(ValueError, match="the model needs 32x32"):
        evaluate_meshes(est, [procedural_car(1)], renderer=Renderer(size=16))


# ---- EPFL Multi-View Car ---------------------------------------------------------------------------

def write_epfl(root, frames=4, per360=4, frontal=(2,), sense=(1,), n=2, with_bbox=True, images=True,
               times="uniform"):
    """An epfl-gims08 tree in the published layout: tripod-seq/tripod-seq.txt, times.txt, images, boxes.

    ``times``: "uniform" (a frame every 2 s), None (no times.txt) or a list of seconds for
    every sequence.
    """
    from skimage.io import imsave

    folder = root / "tripod-seq"
    folder.mkdir(parents=True)
    frontal = list(frontal) * n if len(frontal) == 1 else list(frontal)
    sense = list(sense) * n if len(sense) == 1 else list(sense)
    lines = [f"{n} 16 12", " ".join([str(frames)] * n), "tripod_seq_%02i_%03i.jpg"]
    if with_bbox:
        lines.append("bbox_%02i.txt")
    lines += [" ".join([str(per360)] * n), " ".join(map(str, frontal)), " ".join(map(str, sense))]
    (folder / "tripod-seq.txt").write_text("\n".join(lines) + "\n")
    if times is not None:
        seconds = [2 * f for f in range(frames)] if times == "uniform" else list(times)
        (folder / "times.txt").write_text("".join(" ".join(map(str, seconds)) + " \n" for _ in range(n)))
    for s in range(1, n + 1):
        if with_bbox:
            (folder / f"bbox_{s:02d}.txt").write_text("".join(f"{2} {1} {8} {6}\n" for _ in range(frames)))
        if images:
            for f in range(1, frames + 1):
                img = np.full((12, 16, 3), (40 * s) % 256, np.uint8)
                imsave(folder / f"tripod_seq_{s:02d}_{f:03d}.jpg", img, check_contrast=False)
    return folder


def test_epfl_reader_angles_split_and_boxes(tmp_path):
    # Without times.txt the angles come from the frame numbers, with a warning.
    write_epfl(tmp_path, frames=5, per360=9, frontal=(2, 3), sense=(1, -1), n=2, times=None)
    with pytest.warns(RuntimeWarning, match="no times.txt beside .*angles from frame numbers"):
        ds = EPFLCars(tmp_path, split=[1, 2])
    assert ds.labels == "frames"
    assert len(ds) == 10 and ds.width == 16 and ds.height == 12
    s1 = [s for s in ds.samples if s.sequence == 1]
    # Frame 9 ends the first turn: 8 steps of 45 degrees. Sequence 1 turns clockwise (+1), frontal
    # at frame 2: our azimuth goes down.
    assert [s.turntable_angle for s in s1] == [315.0, 0.0, 45.0, 90.0, 135.0]
    assert [s.azimuth for s in s1] == [45.0, 0.0, 315.0, 270.0, 225.0]
    s2 = [s for s in ds.samples if s.sequence == 2]  # counter-clockwise, frontal at frame 3
    assert [s.azimuth for s in s2] == [270.0, 315.0, 0.0, 45.0, 90.0]
    assert s1[0].path.name == "tripod_seq_01_001.jpg" and s1[0].box == (2.0, 1.0, 10.0, 7.0)
    assert ds.groups.tolist() == [1] * 5 + [2] * 5
    x = ds.load(size=32)
    assert x.shape == (10, 3, 32, 32)
    # The 8x6 box scaled to 32 wide is 24 high, centred: rows 4..27 hold the crop, the rest is zero.
    assert float(x[0, :, :4].abs().max()) == 0.0 and float(x[0, 0, 16, 16]) == pytest.approx(40 / 255, abs=0.02)


def test_epfl_labels_come_from_the_capture_times(tmp_path):
    # The standard labels: constant angular velocity in time, not in frames. Frames 1-4 make the
    # first full turn in 4 s (90 degrees a second); the frontal view is frame 2, at t = 1 s.
    write_epfl(tmp_path, frames=6, per360=4, frontal=(2,), sense=(-1,), n=1, times=[0, 1, 3, 4, 6, 7])
    ds = EPFLCars(tmp_path, split=[1])
    assert ds.labels == "times" and ds.sequences[1].times == (0, 1, 3, 4, 6, 7)
    assert [s.turntable_angle for s in ds.samples] == [270.0, 0.0, 180.0, 270.0, 90.0, 180.0]
    # Counter-clockwise (-1) is this project's sense: the azimuth is the turntable angle.
    assert [s.azimuth for s in ds.samples] == [270.0, 0.0, 180.0, 270.0, 90.0, 180.0]
    # The frame numbers alone would give 120 degrees a frame (3 steps to frame 4, which ends the turn).
    assert EPFLSequence(1, 6, 4.0, 2, -1).turntable_angle([1, 2, 3, 4, 5, 6]).tolist() == \
        [240.0, 0.0, 120.0, 240.0, 0.0, 120.0]
    # At a constant capture rate the two agree.
    timed = EPFLSequence(1, 6, 4.0, 2, -1, times=(0, 2, 4, 6, 8, 10))
    assert timed.turntable_angle([1, 2, 3, 4, 5, 6]).tolist() == [240.0, 0.0, 120.0, 240.0, 0.0, 120.0]
    with pytest.raises(ValueError, match=r"frames are whole numbers within 1..6, got 0"):
        timed.turntable_angle(0)


def test_epfl_standard_splits_and_layout_without_box_line(tmp_path):
    write_epfl(tmp_path, frames=2, per360=2, n=20, with_bbox=False, images=False)
    test = EPFLCars(tmp_path / "tripod-seq", split="test", check_files=False)
    assert sorted({s.sequence for s in test.samples}) == list(range(11, 21))
    assert all(s.box is None for s in test.samples)
    train = EPFLCars(tmp_path, split="train", check_files=False)
    assert sorted({s.sequence for s in train.samples}) == list(range(1, 11))
    with pytest.raises(ValueError, match="tripod_seq_11_001.jpg is missing"):
        EPFLCars(tmp_path, split="test")


def test_epfl_reader_errors(tmp_path):
    with pytest.raises(ValueError, match="no tripod-seq.txt"):
        EPFLCars(tmp_path)
    folder = write_epfl(tmp_path, n=2, images=False)
    meta = folder / "tripod-seq.txt"
    lines = meta.read_text().splitlines()
    meta.write_text("\n".join(lines[:1] + ["4"] + lines[2:]) + "\n")  # one frame count for two sequences
    with pytest.raises(ValueError, match=r"tripod-seq.txt:2: expected 2 values \(frames per sequence\)"):
        EPFLCars(tmp_path, split="all", check_files=False)
    meta.write_text("\n".join(["2 376"] + lines[1:]) + "\n")
    with pytest.raises(ValueError, match=r"tripod-seq.txt:1: expected the number of sequences and the image "
                                         r"width and height \(e.g. 20 376 250\), got 2 376"):
        EPFLCars(tmp_path, split="all", check_files=False)
    meta.write_text("\n".join(["2"] + lines[1:]) + "\n")  # the count alone: accepted, no image size
    ds = EPFLCars(tmp_path, split="all", check_files=False)
    assert ds.width is None and len(ds) == 8
    meta.write_text("\n".join(lines[:-2] + ["2 5", lines[-1]]) + "\n")
    with pytest.raises(ValueError, match=r"sequence 2: the frontal frame must be within 1..4, got 5"):
        EPFLCars(tmp_path, split="all", check_files=False)
    meta.write_text("\n".join(lines[:-1] + ["1 2"]) + "\n")
    with pytest.raises(ValueError, match="rotation sense must be \\+1 or -1, got 2"):
        EPFLCars(tmp_path, split="all", check_files=False)
    meta.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=r"sequences 1-2, not \[11"):
        EPFLCars(tmp_path, split="test", check_files=False)
    times = folder / "times.txt"
    for text, message in [("0 2 4 6\n", r"times.txt: capture times for 1 of the 2 sequences"),
                          ("0 2 4 6\n0 2 4\n", r"times.txt:2: 3 capture times for the 4 frames of sequence 2"),
                          ("0 2 4 6\n0 2 x 6\n", r"times.txt:2: expected capture times in seconds"),
                          ("0 2 4 6\n0 0 0 0\n", r"times.txt:2: sequence 2: the full turn ends at frame 4")]:
        times.write_text(text)
        with pytest.raises(ValueError, match=message):
            EPFLCars(tmp_path, split="all", check_files=False)


# ---- PASCAL3D+ ----------------------------------------------------------------------------------------

OBJECT_FIELDS = ["class", "bbox", "viewpoint", "truncated", "occluded", "difficult"]


def _objects(rows):
    objs = np.zeros((1, len(rows)), dtype=[(f, "O") for f in OBJECT_FIELDS])
    for i, r in enumerate(rows):
        objs[0, i] = tuple(r[f] for f in OBJECT_FIELDS)
    return objs


def _car(bbox, viewpoint, cls="car", difficult=0, truncated=0, occluded=0):
    return {"class": cls, "bbox": np.array(bbox, np.float64), "viewpoint": viewpoint,
            "truncated": truncated, "occluded": occluded, "difficult": difficult}


def write_pascal(root):
    from scipy.io import savemat
    from skimage.io import imsave

    ann, img = root / "Annotations" / "car_pascal", root / "Images" / "car_pascal"
    ann.mkdir(parents=True)
    img.mkdir(parents=True)
    fine = {"azimuth": 30.0, "elevation": 10.0, "distance": 5.0, "azimuth_coarse": 45.0, "elevation_coarse": 0.0}
    coarse = {"azimuth": 0.0, "elevation": 0.0, "distance": 0.0, "azimuth_coarse": 90.0, "elevation_coarse": 15.0}
    rows = [_car([11, 21, 40, 50], fine), _car([1, 1, 20, 20], coarse), _car([5, 5, 9, 9], fine, cls="bicycle"),
            _car([2, 2, 30, 30], fine, difficult=1), _car([3, 3, 8, 8], np.zeros((0, 0)))]
    savemat(ann / "2008_000001.mat", {"record": {"filename": "2008_000001.jpg", "objects": _objects(rows),
                                                 "imgsize": np.array([64, 64, 3])}})
    single = [_car([1, 1, 64, 64], {"azimuth": 180.0, "elevation": 5.0, "distance": 4.0})]
    savemat(ann / "2008_000002.mat", {"record": {"filename": "2008_000002.jpg", "objects": _objects(single)}})
    for name in ("2008_000001.jpg", "2008_000002.jpg"):
        imsave(img / name, np.full((64, 64, 3), 90, np.uint8), check_contrast=False)


def test_pascal3d_reader(tmp_path):
    write_pascal(tmp_path)
    ds = Pascal3DCars(tmp_path)
    assert [(s.record, s.index) for s in ds.samples] == [("2008_000001", 1), ("2008_000001", 2), ("2008_000002", 1)]
    first, coarse, single = ds.samples
    # PASCAL3D+'s camera azimuth a becomes -a here; coarse annotations (distance 0) use azimuth_coarse.
    assert (first.pascal_azimuth, first.azimuth, first.elevation) == (30.0, 330.0, 10.0)
    assert (coarse.pascal_azimuth, coarse.azimuth, coarse.elevation) == (90.0, 270.0, 15.0)
    assert single.azimuth == 180.0
    assert first.box == (10.0, 20.0, 40.0, 50.0)  # 1-based inclusive -> 0-based exclusive
    assert Pascal3DCars(tmp_path, azimuth_sense=1).samples[0].azimuth == 30.0
    assert len(Pascal3DCars(tmp_path, include_difficult=True)) == 4
    assert ds.load(size=32).shape == (3, 3, 32, 32)
    # VOC image-set files: first column, rows marked -1 skipped.
    (tmp_path / "car_val.txt").write_text("2008_000001  1\n2008_000002 -1\n")
    assert {s.record for s in Pascal3DCars(tmp_path, ids=tmp_path / "car_val.txt").samples} == {"2008_000001"}


def test_pascal3d_reader_errors(tmp_path):
    with pytest.raises(ValueError, match="Annotations/car_pascal is not a directory"):
        Pascal3DCars(tmp_path)
    write_pascal(tmp_path)
    (tmp_path / "Annotations" / "car_pascal" / "bad.mat").write_bytes(b"nope")
    with pytest.raises(ValueError, match="bad.mat: not a PASCAL3D\\+ annotation"):
        Pascal3DCars(tmp_path)
    with pytest.raises(ValueError, match="azimuth_sense must be"):
        Pascal3DCars(tmp_path, azimuth_sense=0)
    (tmp_path / "Images" / "car_pascal" / "2008_000002.jpg").unlink()
    with pytest.raises(ValueError, match="2008_000002.jpg is missing"):
        Pascal3DCars(tmp_path, ids=["2008_000002"])


def test_average_viewpoint_precision_hand_made():
    gt = [("a", (0, 0, 10, 10), 0.0, False), ("a", (20, 20, 30, 30), 90.0, False), ("b", (0, 0, 10, 10), 180.0, False),
          ("b", (50, 50, 60, 60), 0.0, True)]
    dets = [("a", (0, 0, 10, 10), 0.9, 5.0),        # right box, right bin (bin 0 of 24)
            ("a", (20, 20, 30, 31), 0.8, 150.0),    # right box, wrong bin
            ("b", (30, 30, 40, 40), 0.7, 0.0),      # no overlap: false positive
            ("b", (50, 50, 60, 60), 0.65, 0.0),     # a difficult object: ignored
            ("b", (1, 0, 10, 10), 0.6, 182.0)]      # right box, right bin
    r = average_viewpoint_precision(dets, gt, bins=24)
    assert r["ap"] == pytest.approx(1 / 3 + 1 / 3 + 1 / 3 * 0.75)
    assert r["avp"] == pytest.approx(1 / 3 + 1 / 3 * 0.5 + 1 / 3 * 0.5)
    assert r["viewpoint_accuracy"] == pytest.approx(2 / 3)


def test_crop_to_square_pads_with_zeros():
    img = np.full((20, 40, 3), 255, np.uint8)
    x = crop_to_square(img, (0, 0, 40, 10), 16)  # a 40x10 box: 16 wide, 4 high
    assert x.shape == (3, 16, 16)
    assert float(x[:, 6:10].min()) == pytest.approx(1.0) and float(x[:, :6].max()) == 0.0
    with pytest.raises(ValueError, match="does not overlap"):
        crop_to_square(img, (50, 50, 60, 60), 16)


def test_annotated_boxes_are_cut_from_the_stored_pixels(tmp_path):
    """Data set boxes refer to the pixels as stored, so a file's EXIF orientation is not applied."""
    from types import SimpleNamespace

    from PIL import Image

    from orbitnet.datasets import load_crops

    stored = np.zeros((50, 100, 3), np.uint8)
    stored[:, 60:] = 255  # the annotated car: the right 40 columns as stored
    im = Image.fromarray(stored)
    exif = im.getexif()
    exif[0x0112] = 6  # viewers turn it by 90 degrees into a 50x100 portrait
    im.save(tmp_path / "car.jpg", exif=exif, quality=95)
    x = load_crops([SimpleNamespace(path=tmp_path / "car.jpg", box=(60, 0, 100, 50))], size=16)
    assert x.shape == (1, 3, 16, 16) and float(x.mean()) > 0.7  # the white box, padded by rows


# ---- plots --------------------------------------------------------------------------------------------

def test_plots_write_pngs(tmp_path, renderer32):
    from orbitnet import plots
    from orbitnet.meshes import procedural_car
    from orbitnet.pose import compare_orbits

    az = np.arange(8) * 45.0
    imgs = renderer32.render_orbits([renderer32.add(procedural_car(2))], azimuths=az, elevations=[20])[0, 0]
    f = latent(az).numpy()
    written = [plots.plot_orbit(tmp_path / "orbit.png", f, imgs, az),
               plots.plot_orbit(tmp_path / "bare.png", f),
               plots.plot_error_histogram(tmp_path / "hist.png", {"bin": [0, 5, 20, 170], "fourier": [1, 2, 3, 179]}),
               plots.plot_polar_confusion(tmp_path / "confusion.png", az, np.mod(az + [0, 5, 180, 20] * 2, 360))]
    c = compare_orbits(orbit(latent([0.0]), 36), orbit(latent([25.0]), 36))
    written.append(plots.plot_metric_curve(tmp_path / "curve.png", c.curve[0], c))
    for path in written:
        w, h = png_size(path)
        assert 300 <= w <= 2000 and 250 <= h <= 2000, (path, w, h)
    with pytest.raises(ValueError, match=r"f_pose must have shape \(N, 2\)"):
        plots.plot_orbit(tmp_path / "x.png", np.zeros((3, 3)))
    with pytest.raises(ValueError, match="one view per f_pose"):
        plots.plot_orbit(tmp_path / "x.png", f, imgs[:3])
    with pytest.raises(ValueError, match="equal length"):
        plots.plot_polar_confusion(tmp_path / "x.png", [0, 1], [0])


# ---- the protocol on photographs ------------------------------------------------------------------


def test_evaluate_dataset_on_epfl_sequences(tmp_path, renderer32):
    from orbitnet.evaluate import evaluate_dataset

    write_epfl(tmp_path, frames=5, per360=5, n=12)
    test = EPFLCars(tmp_path, split=[11, 12])
    est = tiny_estimator()
    res = evaluate_dataset(est, test, renderer32, reference_elevation=20.0)
    p = res.protocol
    assert p["meshes"] == ["sequence 11", "sequence 12"] and p["images"] == 10
    assert p["relative_pairs"] == 2 * 10 and p["reference"]["elevation"] == 20.0
    assert res.reports["relative"]["fourier"]["n"] == 20 and res.reports["absolute"]["fourier"]["n"] == 10
    # The estimates are the model's own on the same crops: relative within a sequence...
    i, j = res.relative["index"][3]
    x = test.load(32)
    assert res.relative["fourier"][3] == pytest.approx(est.difference(x[i], x[j]), abs=1e-3)
    assert res.relative["true"][3] == pytest.approx(wrap_degrees(test.azimuths[j] - test.azimuths[i]))
    # ...and absolute against the reference car rendered at the reference elevation.
    from orbitnet.data import composite_batch
    from orbitnet.evaluate import REFERENCE_CAR_SEED
    from orbitnet.meshes import procedural_car

    ref = renderer32.add(procedural_car(REFERENCE_CAR_SEED))
    view = composite_batch(renderer32.render_orbits([ref], azimuths=[0.0], elevations=[20.0])[0, 0], 0.0)
    renderer32.unload(ref)
    assert res.absolute["fourier"][7] == pytest.approx(est.absolute(x[7], reference=(view[0], 0.0)), abs=1e-3)
    per = res.per_mesh()
    assert [per[f"sequence {s}"]["relative"]["n"] for s in (11, 12)] == [10, 10]
    assert res.views["images"].shape == (5, 32, 32, 3)
    json.dumps(res.to_json())  # plain values only


def test_evaluate_dataset_on_pascal3d_uses_each_objects_elevation(tmp_path, renderer32):
    from orbitnet.evaluate import evaluate_dataset

    write_pascal(tmp_path)
    ds = Pascal3DCars(tmp_path)
    res = evaluate_dataset(tiny_estimator(), ds, renderer32)
    assert set(res.reports) == {"absolute"} and res.relative == {}
    assert res.reports["absolute"]["bin"]["n"] == 3 and res.protocol["relative_pairs"] == 0
    assert res.absolute["elevation"].tolist() == [10.0, 15.0, 5.0]
    # Each object is gauged against the reference rendered at its nearest set elevation: 15 -> 10
    # (the first of two equally near ones), 5 -> 0.
    from orbitnet.data import composite_batch
    from orbitnet.evaluate import REFERENCE_CAR_SEED
    from orbitnet.meshes import procedural_car

    est, x = tiny_estimator(), ds.load(32)
    ref = renderer32.add(procedural_car(REFERENCE_CAR_SEED))
    views = composite_batch(renderer32.render_orbits([ref], azimuths=[0.0], elevations=[0.0, 10.0])[0, :, 0], 0.0)
    renderer32.unload(ref)
    for i, view in ((0, 1), (1, 1), (2, 0)):
        assert res.absolute["fourier"][i] == pytest.approx(est.absolute(x[i], reference=(views[view], 0.0)), abs=1e-3)
    assert res.protocol["reference"]["elevation"].startswith("nearest of -10, 0, 10")
    assert "absolute/fourier" in res.table() and "relative" not in res.table()
    with pytest.raises(ValueError, match="reference_elevation must be within"):
        evaluate_dataset(tiny_estimator(), ds, renderer32, reference_elevation=95)
    from types import SimpleNamespace

    with pytest.raises(ValueError, match="SimpleNamespace: no samples to evaluate"):
        evaluate_dataset(tiny_estimator(), SimpleNamespace(samples=[], azimuths=np.zeros(0)), renderer32)
