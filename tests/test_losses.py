"""Loss terms on hand-made tensors, and a short optimisation whose loss falls."""

import itertools
import math

import pytest
import torch

from orbitnet.losses import STAGE_WEIGHTS, AnchorLoss, OrbitLoss, PairLoss, RadiusLoss, ReconstructionLoss
from orbitnet.model import OrbitNet, OrbitNetConfig, OrbitNetOutput, rotate

K = 36
C = 0.8


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)


def on_circle(angles, r=C):
    a = torch.as_tensor(angles, dtype=torch.float32)
    return torch.stack([r * torch.cos(a), r * torch.sin(a)], dim=1)  # (B, 2)


def hand_output(f_pose1, f_pose2, pose_diff, recon1=None, recon2=None):
    B = f_pose1.shape[0]
    return OrbitNetOutput(
        f_id1=torch.zeros(B, 4),
        f_id2=torch.zeros(B, 4),
        f_pose1=f_pose1,
        f_pose2=f_pose2,
        pose_in1=f_pose1,
        pose_in2=f_pose2,
        swapped=torch.zeros(B, dtype=torch.bool),
        pose_diff=torch.as_tensor(pose_diff, dtype=torch.float32),
        steps=None if recon1 is None else torch.zeros(B, recon1.shape[1]),
        recon1=recon1,
        recon2=recon2,
    )


# ---- radius --------------------------------------------------------------------------


def test_radius_loss_zero_on_circle():
    f = on_circle(torch.linspace(0, 2 * math.pi, 17))
    assert float(RadiusLoss(C)(f)) == pytest.approx(0.0, abs=1e-6)


def test_radius_loss_known_values():
    f = torch.tensor([[0.0, 0.0], [0.4, 0.0], [0.0, -1.0], [0.6, 0.8]])
    # |0.8 - 0| , |0.8 - 0.4| , |0.8 - 1| , |0.8 - 1|
    assert float(RadiusLoss(C)(f)) == pytest.approx((0.8 + 0.4 + 0.2 + 0.2) / 4)
    f0 = torch.zeros(1, 2, requires_grad=True)
    RadiusLoss(C)(f0).backward()
    assert torch.isfinite(f0.grad).all()


def test_radius_loss_bad_arguments():
    with pytest.raises(ValueError, match=r"radius must be within \(0, 1\)"):
        RadiusLoss(1.5)
    with pytest.raises(ValueError, match=r"f_pose must be a tensor of shape \(B, 2\), got \(4,\)"):
        RadiusLoss()(torch.zeros(4))


# ---- pair ----------------------------------------------------------------------------


def test_pair_loss_zero_for_consistent_pairs():
    n = torch.tensor([0.0, 9.0, 20.0, 4.5, 35.9])
    f1 = on_circle(torch.rand(5) * 6.28)
    f2 = rotate(f1, n, K)
    assert float(PairLoss(K)(f1, f2, n)) == pytest.approx(0.0, abs=1e-6)


def test_pair_loss_known_values():
    f1 = torch.tensor([[C, 0.0], [C, 0.0]])
    # p^9 (quarter turn) sends (c, 0) to (0, c); against (0, -c) the error is 2c.
    f2 = torch.tensor([[0.0, C], [0.0, -C]])
    assert float(PairLoss(K)(f1, f2, 9.0)) == pytest.approx((0.0 + 2 * C) / 2, abs=1e-6)
    # Continuous difference: 4.5 steps = 45 degrees.
    f2 = torch.tensor([[C / math.sqrt(2), C / math.sqrt(2)], [C, 0.0]])
    expected = (0.0 + 2 * C * math.sin(math.radians(45) / 2)) / 2  # chord of 45 degrees
    assert float(PairLoss(K)(f1, f2, torch.tensor([4.5, 4.5]))) == pytest.approx(expected, abs=1e-6)


def test_pair_loss_bad_arguments():
    with pytest.raises(ValueError, match="K must be a positive integer, got 0"):
        PairLoss(0)
    with pytest.raises(ValueError, match="f_pose1 and f_pose2 must have the same shape"):
        PairLoss()(torch.zeros(2, 2), torch.zeros(3, 2), 1.0)


# ---- reconstruction ------------------------------------------------------------------


def test_reconstruction_loss_known_values():
    r = torch.zeros(2, 3, 3, 4, 4)
    t1 = torch.full_like(r, 0.5)
    t2 = torch.zeros_like(r)
    # Branch 1 error 0.25 per value, branch 2 none: mean 0.125.
    assert float(ReconstructionLoss()(r, r, t1, t2)) == pytest.approx(0.125)
    # "sum": squared norm per view, 3*4*4 values.
    assert float(ReconstructionLoss("sum")(r, r, t1, t2)) == pytest.approx(0.125 * 48)


def test_reconstruction_loss_matches_paper_formula_on_full_orbit():
    B, Kf = 3, 6
    r1, r2, t1, t2 = (torch.rand(B, Kf, 3, 4, 4) for _ in range(4))
    paper = (((r1 - t1) ** 2).sum() + ((r2 - t2) ** 2).sum()) / (2 * Kf * B)
    torch.testing.assert_close(ReconstructionLoss("sum")(r1, r2, t1, t2), paper)
    torch.testing.assert_close(ReconstructionLoss("mean")(r1, r2, t1, t2), paper / 48)


def test_reconstruction_loss_on_view_subsets_is_unbiased():
    B, Kf, S = 2, 5, 2
    r1, r2, t1, t2 = (torch.rand(B, Kf, 3, 4, 4) for _ in range(4))
    loss = ReconstructionLoss()
    full = loss(r1, r2, t1, t2)
    # Averaged over every equally likely subset of S views, the subset loss is the full loss.
    subsets = [list(c) for c in itertools.combinations(range(Kf), S)]
    mean_subset = sum(loss(r1[:, c], r2[:, c], t1[:, c], t2[:, c]) for c in subsets) / len(subsets)
    torch.testing.assert_close(mean_subset, full)


def test_reconstruction_loss_with_missing_targets():
    r = torch.zeros(3, 2, 3, 4, 4, requires_grad=True)
    t = torch.full((3, 2, 3, 4, 4), 0.5)
    t[1] = float("nan")  # a real image's row: no target, whatever it holds
    mask = torch.tensor([True, False, True])
    assert float(ReconstructionLoss()(r, r, t, t, mask).detach()) == pytest.approx(0.25)
    none = ReconstructionLoss()(r, r, None, None)
    assert float(none.detach()) == 0.0
    none.backward()
    assert r.grad is not None and float(r.grad.abs().sum()) == 0.0
    no_rows = ReconstructionLoss()(r, r, t, t, torch.zeros(3, dtype=torch.bool))
    assert float(no_rows.detach()) == 0.0


def test_reconstruction_loss_bad_arguments():
    r = torch.zeros(2, 3, 3, 4, 4)
    with pytest.raises(ValueError, match="pixel_reduction must be 'mean' or 'sum', got 'max'"):
        ReconstructionLoss("max")
    with pytest.raises(ValueError, match="give targets for both branches or for neither"):
        ReconstructionLoss()(r, r, r, None)
    with pytest.raises(ValueError, match=r"target2 must have the reconstructions' shape \(2, 3, 3, 4, 4\)"):
        ReconstructionLoss()(r, r, r, r[:, :2])
    with pytest.raises(ValueError, match="target1 must be a float tensor"):
        ReconstructionLoss()(r, r, r.to(torch.uint8), r)
    with pytest.raises(ValueError, match=r"has_target must be a bool tensor of shape \(B,\) = \(2,\)"):
        ReconstructionLoss()(r, r, r, r, torch.ones(2))


# ---- combined ------------------------------------------------------------------------


def test_stage_weights():
    assert OrbitLoss.for_stage(1).weights == (100.0, 1.0, 3.0) == STAGE_WEIGHTS[1]
    assert OrbitLoss.for_stage(2).weights == (100.0, 1.0, 5.0) == STAGE_WEIGHTS[2]
    with pytest.raises(ValueError, match=r"stage must be one of \[1, 2\], got 3"):
        OrbitLoss.for_stage(3)
    with pytest.raises(ValueError, match="weights must be three non-negative numbers"):
        OrbitLoss((1.0, 2.0))


@pytest.mark.parametrize("stage", [1, 2])
def test_orbit_loss_combines_terms(stage):
    f1 = torch.tensor([[C, 0.0], [0.0, 0.0]])
    f2 = torch.tensor([[0.0, -C], [0.4, 0.0]])
    r = torch.zeros(2, 3, 3, 8, 8)
    t = torch.full_like(r, 0.1)
    out = hand_output(f1, f2, torch.tensor([9.0, 0.0]), r, r)
    total, terms = OrbitLoss.for_stage(stage)(out, t, t)
    recon, radius = 0.01, (0.0 + 0.8 + 0.0 + 0.4) / 4
    pair = (2 * C + 0.4) / 2
    b1, b2, b3 = STAGE_WEIGHTS[stage]
    assert terms["recon"] == pytest.approx(recon)
    assert terms["radius"] == pytest.approx(radius)
    assert terms["pair"] == pytest.approx(pair, abs=1e-6)
    assert float(total) == pytest.approx(b1 * recon + b2 * radius + b3 * pair, rel=1e-5)
    assert terms["total"] == pytest.approx(float(total))
    assert all(isinstance(v, float) for v in terms.values())


def test_orbit_loss_real_images_only_latent_constraints():
    f1 = on_circle([0.0, 1.0])
    f2 = rotate(f1, 3.0, K) * 0.5  # right direction, wrong radius
    total, terms = OrbitLoss.for_stage(2)(hand_output(f1, f2, 3.0))
    assert terms["recon"] == 0.0
    assert terms["radius"] == pytest.approx((0.0 + 0.4) / 2, abs=1e-6)
    assert float(total) == pytest.approx(terms["radius"] + 5 * terms["pair"], rel=1e-5)
    with pytest.raises(ValueError, match=r"targets were given but the model decoded nothing"):
        OrbitLoss()(hand_output(f1, f2, 3.0), torch.zeros(2, 1, 3, 8, 8), torch.zeros(2, 1, 3, 8, 8))
    out = hand_output(f1, f2, 3.0)
    out.pose_diff = None
    with pytest.raises(ValueError, match="the pair loss needs the pair labels"):
        OrbitLoss()(out)


def test_few_steps_on_fixed_batch_reduce_total_loss():
    cfg = OrbitNetConfig(conv_widths=(8, 16, 16, 32), fc_widths=(64, 32), id_dim=16, decode_views=4)
    model = OrbitNet(cfg)
    loss_fn = OrbitLoss.for_stage(1, K=cfg.K, radius=cfg.radius)
    opt = torch.optim.RMSprop(model.parameters(), lr=1e-3)
    B = 4
    x1, x2 = torch.rand(B, 3, 64, 64), torch.rand(B, 3, 64, 64)
    n = torch.tensor([1.0, 5.5, 12.0, 30.0])
    steps = model.sample_steps(B, generator=torch.Generator().manual_seed(0))
    # A target a small network can start to fit in a few steps: colour ramps.
    ramp = torch.linspace(0, 1, 64)
    img = torch.stack([ramp.expand(64, 64), ramp[:, None].expand(64, 64), torch.full((64, 64), 0.1)])
    t1 = t2 = img.expand(B, 4, 3, 64, 64)
    history = []
    for _ in range(25):
        total, terms = loss_fn(model(x1, x2, n, steps), t1, t2)
        opt.zero_grad()
        total.backward()
        opt.step()
        history.append(terms)
    first, last = history[0], history[-1]
    assert last["total"] < 0.7 * first["total"]
    assert last["recon"] < 0.7 * first["recon"]
    assert last["pair"] < first["pair"]


def test_pair_loss_on_the_circle_constrains_the_angle_only():
    from orbitnet.losses import PairLoss

    f1 = torch.tensor([[0.1, 0.0], [0.5, 0.0]])
    f2 = torch.tensor([[0.0, 2.0], [-0.3, 0.0]])
    N = torch.tensor([9.0, 9.0])  # 90 degrees at K = 36
    raw = PairLoss(36)(f1, f2, N)
    circle = PairLoss(36, on_circle=0.8)(f1, f2, N)
    # Pair 0 agrees in angle (raw error 1.9), pair 1 is 90 degrees off: 0.8 * sqrt(2) on the circle.
    expected_raw = (1.9 + torch.linalg.vector_norm(torch.tensor([-0.3, -0.5]))) / 2
    assert torch.allclose(raw, expected_raw, atol=1e-5)
    assert torch.allclose(circle, torch.tensor(0.8 * 2**0.5 / 2), atol=1e-5)
    # Scaling the poses towards the origin cannot lower it (no collapse incentive).
    assert torch.allclose(PairLoss(36, on_circle=0.8)(0.01 * f1, 0.01 * f2, N), circle, atol=1e-4)
    with pytest.raises(ValueError, match="on_circle must be a positive radius or None"):
        PairLoss(36, on_circle=0.0)


# ---- anchor (not in the paper) -------------------------------------------------------


def test_anchor_loss_zero_at_the_known_azimuth_and_known_values():
    theta = torch.tensor([0.0, 90.0, 200.0, 359.0])
    exact = on_circle(torch.deg2rad(theta))
    assert float(AnchorLoss(C)(exact, theta)) == pytest.approx(0.0, abs=1e-6)
    # The opposite point is 2c away; the centre is c away.
    assert float(AnchorLoss(C)(-exact, theta)) == pytest.approx(2 * C, abs=1e-5)
    assert float(AnchorLoss(C)(torch.zeros(4, 2), theta)) == pytest.approx(C, abs=1e-6)


def test_anchor_loss_bad_arguments():
    with pytest.raises(ValueError, match="radius must be within"):
        AnchorLoss(1.5)
    with pytest.raises(ValueError, match=r"theta must be a tensor of shape \(B,\) = \(3,\)"):
        AnchorLoss()(torch.zeros(3, 2), torch.zeros(4))


def test_orbit_loss_adds_the_anchor_only_with_a_weight_and_azimuths():
    theta1, theta2 = torch.tensor([10.0, 50.0]), torch.tensor([30.0, 140.0])
    f1 = on_circle(torch.deg2rad(theta1 + 90))  # a quarter turn off the anchor
    f2 = on_circle(torch.deg2rad(theta2 + 90))
    out = hand_output(f1, f2, (theta2 - theta1) / 10)
    off, t_off = OrbitLoss(anchor_weight=0.0)(out, theta1=theta1, theta2=theta2)
    on, t_on = OrbitLoss(anchor_weight=2.0)(out, theta1=theta1, theta2=theta2)
    unanchored, t_un = OrbitLoss(anchor_weight=2.0)(out)
    quarter = C * math.sqrt(2)  # chord of a quarter turn
    assert t_on["anchor"] == pytest.approx(quarter, abs=1e-5)
    assert float(on) == pytest.approx(float(off) + 2.0 * quarter, abs=1e-4)
    assert t_off["anchor"] == 0.0 and float(unanchored) == pytest.approx(float(off))
    with pytest.raises(ValueError, match="theta1, theta2"):
        OrbitLoss(anchor_weight=1.0)(out, theta1=theta1)
    with pytest.raises(ValueError, match="anchor_weight must be a non-negative number"):
        OrbitLoss(anchor_weight=-1.0)


def test_a_scheduled_anchor_weight_replaces_the_modules_and_still_measures_at_zero():
    theta1, theta2 = torch.tensor([10.0, 50.0]), torch.tensor([30.0, 140.0])
    f1 = on_circle(torch.deg2rad(theta1 + 90)).requires_grad_()
    out = hand_output(f1, on_circle(torch.deg2rad(theta2 + 90)), (theta2 - theta1) / 10)
    loss = OrbitLoss(anchor_weight=2.0)
    off, _ = OrbitLoss(anchor_weight=0.0)(out, theta1=theta1, theta2=theta2)
    half, t_half = loss(out, theta1=theta1, theta2=theta2, anchor_weight=1.0)
    assert t_half["total"] == pytest.approx(float(off.detach()) + 1.0 * t_half["anchor"], abs=1e-4)
    # Annealed to 0: the total is the paper's, the anchor distance is still logged, no gradient from it.
    gone, t_gone = loss(out, theta1=theta1, theta2=theta2, anchor_weight=0.0)
    assert t_gone["total"] == pytest.approx(float(off.detach()), abs=1e-6) and t_gone["anchor"] == pytest.approx(
        C * math.sqrt(2)
    )
    (g_gone,) = torch.autograd.grad(gone, f1)
    (g_off,) = torch.autograd.grad(off, f1, retain_graph=True)
    assert torch.allclose(g_gone, g_off)
    # A run without an anchor measures nothing.
    assert OrbitLoss()(out, theta1=theta1, theta2=theta2, anchor_weight=0.0)[1]["anchor"] == 0.0
    for bad in (-0.5, math.inf, True):
        with pytest.raises(ValueError, match="anchor_weight must be a non-negative number"):
            loss(out, theta1=theta1, theta2=theta2, anchor_weight=bad)
