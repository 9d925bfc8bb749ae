"""Training objective of the orbit generator (paper sections 3.1 and 3.3).

``L_total = beta1 * L_recon + beta2 * L_radius + beta3 * L_pair`` with
``(beta1, beta2, beta3) = (100, 1, 3)`` in stage 1 and ``(100, 1, 5)`` in stage 2.
The fourth constraint, symmetry, is not a loss term: it is the unit swap inside
:meth:`orbitnet.model.OrbitNet.forward`.
"""

from __future__ import annotations

import math
from typing import Dict, Optional, Tuple, Union

import torch
from torch import Tensor, nn

from .model import OrbitNetOutput
from .orbit import check_K, check_pose, rotate

__all__ = ["ReconstructionLoss", "RadiusLoss", "PairLoss", "AnchorLoss", "OrbitLoss", "STAGE_WEIGHTS"]

#: Loss weights ``(beta1, beta2, beta3)`` for (recon, radius, pair), per training stage.
STAGE_WEIGHTS: Dict[int, Tuple[float, float, float]] = {1: (100.0, 1.0, 3.0), 2: (100.0, 1.0, 5.0)}


def _check_radius(radius: float) -> float:
    """``radius`` as a float; ``ValueError`` unless it lies in (0, 1)."""
    if not 0.0 < float(radius) < 1.0:
        raise ValueError(f"radius must be within (0, 1) (f_pose comes from a tanh), got {radius!r}")
    return float(radius)


class ReconstructionLoss(nn.Module):
    """Mean squared error over the decoded orbit views of both branches.

    The paper's loss is ``1 / (2 K N_b) * sum_b (||X1_dec - X1_gt||^2 +
    ||X2_dec - X2_gt||^2)``, each norm summed over the K views of an orbit: the error
    of one view, averaged over views, inputs and the two branches.

    * **Per-view error.** ``pixel_reduction="mean"`` (default) takes the mean squared
      error over the ``C * H * W`` values of a view (the paper calls its objective the
      "mean-squared reconstruction error"; with ``beta1 = 100`` this puts the three
      terms on comparable scales). ``"sum"`` takes the literal squared L2 norm of the
      view, ``C * H * W`` times larger.
    * **Subset of views.** When only ``S`` of the ``K`` views are decoded, the loss
      divides by ``2 * S * N_b`` instead of ``2 * K * N_b``: the mean over the decoded
      views. If each view is decoded with the same probability ``S / K`` (as with
      :func:`orbitnet.model.sample_orbit_steps`: ``S`` distinct views uniformly at
      random), ``E[(1/S) sum_{k in subset} e_k] = (1/S) sum_k (S/K) e_k =
      (1/K) sum_k e_k``, so the loss is an unbiased estimate of the full-orbit loss;
      with ``S = K`` it *is* the full-orbit loss.
    * **Inputs without targets** (stage 2's real images) are excluded with
      ``has_target``; ``N_b`` then counts only the pairs with targets. With no target
      at all the loss is 0 (still connected to the reconstructions, so that every
      decoder parameter gets a, zero, gradient, as DistributedDataParallel expects).

    Parameters
    ----------
    pixel_reduction : {"mean", "sum"}
    """

    def __init__(self, pixel_reduction: str = "mean"):
        super().__init__()
        if pixel_reduction not in ("mean", "sum"):
            raise ValueError(f"pixel_reduction must be 'mean' or 'sum', got {pixel_reduction!r}")
        self.pixel_reduction = pixel_reduction

    def forward(
        self,
        recon1: Tensor,
        recon2: Tensor,
        target1: Optional[Tensor],
        target2: Optional[Tensor],
        has_target: Optional[Tensor] = None,
    ) -> Tensor:
        """Compute ``L_recon``.

        Parameters
        ----------
        recon1, recon2 : Tensor
            ``(B, S, C, H, W)`` decoded orbit views of branch 1 and 2.
        target1, target2 : Tensor or None
            ``(B, S, C, H, W)`` float ground-truth views, in the same order as the
            reconstructions; ``None`` for a batch without targets (both or neither).
        has_target : Tensor, optional
            ``(B,)`` bool, the pairs whose targets are valid (rows of the others are
            ignored, whatever they hold). Default: all.

        Returns
        -------
        Tensor
            Scalar.
        """
        if (target1 is None) != (target2 is None):
            raise ValueError("give targets for both branches or for neither")
        if recon1.dim() != 5 or recon2.shape != recon1.shape:
            raise ValueError(
                f"recon1 and recon2 must both be (B, S, C, H, W), got {tuple(recon1.shape)} and {tuple(recon2.shape)}"
            )
        if target1 is None:
            return (recon1.sum() + recon2.sum()) * 0.0
        for name, t in (("target1", target1), ("target2", target2)):
            if t.shape != recon1.shape:
                raise ValueError(
                    f"{name} must have the reconstructions' shape "
                    f"{tuple(recon1.shape)} (B, S, C, H, W), got {tuple(t.shape)}"
                )
            if not t.is_floating_point():
                raise ValueError(f"{name} must be a float tensor in [0, 1], got {t.dtype}")
        B, S = recon1.shape[:2]
        err = torch.cat([recon1 - target1, recon2 - target2], dim=1)  # (B, 2S, C, H, W)
        err = err.square().flatten(2)  # (B, 2S, C*H*W)
        per_view = err.mean(2) if self.pixel_reduction == "mean" else err.sum(2)  # (B, 2S)
        per_pair = per_view.mean(1)  # (B,)
        if has_target is None:
            return per_pair.mean()
        if has_target.shape != (B,) or has_target.dtype != torch.bool:
            raise ValueError(
                f"has_target must be a bool tensor of shape (B,) = ({B},), "
                f"got {has_target.dtype} {tuple(has_target.shape)}"
            )
        mask = has_target.to(per_pair.device)
        # torch.where, not multiplication: rows without targets may hold NaN or garbage.
        total = torch.where(mask, per_pair, torch.zeros_like(per_pair)).sum()
        return total / mask.sum().clamp(min=1)


class RadiusLoss(nn.Module):
    """``L_radius = |c - ||f_pose||_2|``, averaged over all poses given.

    Parameters
    ----------
    radius : float
        ``c``, the radius of the latent orbit circle (0.8 in the paper).
    """

    def __init__(self, radius: float = 0.8):
        super().__init__()
        self.radius = _check_radius(radius)

    def forward(self, f_pose: Tensor) -> Tensor:
        """``f_pose``: ``(B, 2)`` -> scalar."""
        check_pose(f_pose, "f_pose")
        return (self.radius - torch.linalg.vector_norm(f_pose, dim=1)).abs().mean()


class PairLoss(nn.Module):
    """``L_pair = ||f_pose(theta2) - p^N f_pose(theta1)||_2``, averaged over pairs.

    ``N = ((theta2 - theta1) mod 2 pi) / (2 pi / K)`` in orbit steps; fractional
    ``N`` (continuous azimuths) rotates by the exact angle ``N * 2 pi / K``.

    Parameters
    ----------
    K : int
        Group order.
    on_circle : float or None
        ``None``: the paper's term on the raw pose units. A radius ``c``: both units are first
        projected onto the circle of radius ``c`` (``c f / ||f||``), so the term constrains the
        angle only, which is what the group relation ``f2 = p^N f1`` says on the orbit circle,
        and leaves the radius to ``L_radius``. On the raw units a collapse of every pose to the
        origin lowers ``L_pair`` faster than ``L_radius`` can push back (the pull is about 6x the
        push at the paper's weights: measured ``||f_pose|| -> 0.002`` within 150 steps), after
        which the decoder cannot read the pose and nothing about pose is learned.
    """

    def __init__(self, K: int = 36, on_circle: Optional[float] = None):
        super().__init__()
        check_K(K)
        if on_circle is not None and not on_circle > 0:
            raise ValueError(f"on_circle must be a positive radius or None, got {on_circle!r}")
        self.K = K
        self.on_circle = on_circle

    def forward(self, f_pose1: Tensor, f_pose2: Tensor, pose_diff: Union[float, Tensor]) -> Tensor:
        """``(B, 2)``, ``(B, 2)``, ``N`` scalar or ``(B,)`` -> scalar."""
        check_pose(f_pose1, "f_pose1")
        check_pose(f_pose2, "f_pose2")
        if f_pose1.shape != f_pose2.shape:
            raise ValueError(
                f"f_pose1 and f_pose2 must have the same shape, got {tuple(f_pose1.shape)} and {tuple(f_pose2.shape)}"
            )
        if self.on_circle is not None:

            def project(f: Tensor) -> Tensor:
                return self.on_circle * f / torch.linalg.vector_norm(f, dim=1, keepdim=True).clamp_min(1e-6)

            f_pose1, f_pose2 = project(f_pose1), project(f_pose2)  # (B, 2) each, on the circle
        pred = rotate(f_pose1, pose_diff, self.K)  # (B, 2)
        return torch.linalg.vector_norm(f_pose2 - pred, dim=1).mean()


class AnchorLoss(nn.Module):
    """``L_anchor = ||f_pose - c (cos theta, sin theta)||_2``, averaged over inputs.

    Not in the paper: an optional term for rendered inputs, whose azimuth ``theta`` in the
    canonical frame (front +x, azimuth 0 facing the front) is known exactly. The paper's
    constraints fix the latent orbit only up to a global rotation (its phase); this term fixes
    the phase at ``f_pose(theta) = c (cos theta, sin theta)``, and it gives the encoder a direct
    pose signal from the first step, which the pair and reconstruction terms give only once
    the decoder reads the pose. Relative pose from orbits (the orbit metric) works the same
    with or without it.

    Parameters
    ----------
    radius : float
        ``c``, the radius of the latent orbit circle.
    """

    def __init__(self, radius: float = 0.8):
        super().__init__()
        self.radius = _check_radius(radius)

    def forward(self, f_pose: Tensor, theta: Tensor) -> Tensor:
        """``f_pose``: ``(B, 2)``, ``theta``: ``(B,)`` degrees -> scalar."""
        check_pose(f_pose, "f_pose")
        if not isinstance(theta, Tensor) or theta.shape != f_pose.shape[:1]:
            shape = tuple(theta.shape) if isinstance(theta, Tensor) else type(theta).__name__
            raise ValueError(f"theta must be a tensor of shape (B,) = ({f_pose.shape[0]},), got {shape}")
        a = torch.deg2rad(theta.to(f_pose))
        target = self.radius * torch.stack([torch.cos(a), torch.sin(a)], dim=1)  # (B, 2)
        return torch.linalg.vector_norm(f_pose - target, dim=1).mean()


def _check_weight(anchor_weight) -> float:
    """The anchor's weight as a float; ValueError unless a finite number >= 0."""
    if isinstance(anchor_weight, bool) or not 0.0 <= float(anchor_weight) < math.inf:
        raise ValueError(f"anchor_weight must be a non-negative number, got {anchor_weight!r}")
    return float(anchor_weight)


class OrbitLoss(nn.Module):
    """``beta1 * L_recon + beta2 * L_radius + beta3 * L_pair`` on an :class:`OrbitNetOutput`.

    ``L_radius`` is taken over the poses of both branches, ``L_pair`` over the pairs,
    ``L_recon`` over the pairs with targets (0 when there are none, so a batch of
    real images contributes only the latent constraints).

    Parameters
    ----------
    weights : tuple of float
        ``(beta1, beta2, beta3)``.
    K : int
        Group order, for ``L_pair``.
    radius : float
        ``c``, for ``L_radius``.
    pixel_reduction : {"mean", "sum"}
        See :class:`ReconstructionLoss`.
    pair_on_circle : bool
        Compute ``L_pair`` on the units projected onto the circle of radius ``c`` (see
        :class:`PairLoss`); ``False`` is the paper's raw form.
    anchor_weight : float
        ``beta4`` of the optional :class:`AnchorLoss` on inputs with known azimuths (0: off, as in
        the paper). It is applied only when :meth:`forward` gets the azimuths.
    """

    def __init__(
        self,
        weights: Tuple[float, float, float] = STAGE_WEIGHTS[1],
        K: int = 36,
        radius: float = 0.8,
        pixel_reduction: str = "mean",
        pair_on_circle: bool = False,
        anchor_weight: float = 0.0,
    ):
        super().__init__()
        if len(weights) != 3 or any(float(w) < 0 for w in weights):
            raise ValueError(
                f"weights must be three non-negative numbers (beta1, beta2, beta3), got {tuple(weights)!r}"
            )
        self.weights = tuple(float(w) for w in weights)
        self.recon = ReconstructionLoss(pixel_reduction)
        self.radius = RadiusLoss(radius)
        self.pair = PairLoss(K, on_circle=radius if pair_on_circle else None)
        self.anchor_weight = _check_weight(anchor_weight)
        self.anchor = AnchorLoss(radius)

    @classmethod
    def for_stage(
        cls,
        stage: int,
        K: int = 36,
        radius: float = 0.8,
        pixel_reduction: str = "mean",
        pair_on_circle: bool = False,
        anchor_weight: float = 0.0,
    ) -> "OrbitLoss":
        """The paper's weights for training stage 1 (synthetic) or 2 (+ real images).

        ``OrbitLoss.for_stage(2, K=cfg.K, radius=cfg.radius)`` for an
        :class:`orbitnet.model.OrbitNetConfig` ``cfg``.
        """
        if stage not in STAGE_WEIGHTS:
            raise ValueError(f"stage must be one of {sorted(STAGE_WEIGHTS)}, got {stage!r}")
        return cls(
            STAGE_WEIGHTS[stage],
            K=K,
            radius=radius,
            pixel_reduction=pixel_reduction,
            pair_on_circle=pair_on_circle,
            anchor_weight=anchor_weight,
        )

    def forward(
        self,
        output: OrbitNetOutput,
        target1: Optional[Tensor] = None,
        target2: Optional[Tensor] = None,
        has_target: Optional[Tensor] = None,
        theta1: Optional[Tensor] = None,
        theta2: Optional[Tensor] = None,
        anchor_weight: Optional[float] = None,
    ) -> Tuple[Tensor, Dict[str, float]]:
        """Total loss and its terms.

        Parameters
        ----------
        output : OrbitNetOutput
            From :meth:`orbitnet.model.OrbitNet.forward`; needs ``pose_diff``.
        target1, target2 : Tensor, optional
            ``(B, S, C, H, W)`` target orbit views at ``output.steps`` from each input's
            own azimuth; ``None`` when the batch has none.
        has_target : Tensor, optional
            ``(B,)`` bool for a batch where only some pairs have targets.
        theta1, theta2 : Tensor, optional
            ``(B,)`` azimuths of the inputs in degrees in the canonical frame, for the anchor
            term (ignored when ``anchor_weight`` is 0; both or neither).
        anchor_weight : float, optional
            The anchor's weight for this call (a schedule's, see
            :meth:`orbitnet.train.TrainConfig.anchor_weight_at`); ``None``: the module's. With
            the module's weight positive, the anchor term is measured even at weight 0 (without
            gradient), so a log shows whether the phase holds once the anchor is gone.

        Returns
        -------
        total : Tensor
            Scalar, differentiable.
        terms : dict of str to float
            ``"recon"``, ``"radius"``, ``"pair"``, ``"anchor"`` (unweighted; 0 when off) and
            ``"total"``, detached Python floats for logging.
        """
        if output.pose_diff is None:
            raise ValueError("the pair loss needs the pair labels: call the model with pose_diff")
        f_pose = torch.cat([output.f_pose1, output.f_pose2])  # (2B, 2)
        l_radius = self.radius(f_pose)
        l_pair = self.pair(output.f_pose1, output.f_pose2, output.pose_diff)
        if output.recon1 is not None:
            l_recon = self.recon(output.recon1, output.recon2, target1, target2, has_target)
        elif target1 is not None or target2 is not None:
            raise ValueError("targets were given but the model decoded nothing (decode=False)")
        else:
            l_recon = f_pose.new_zeros(())
        b1, b2, b3 = self.weights
        total = b1 * l_recon + b2 * l_radius + b3 * l_pair
        if (theta1 is None) != (theta2 is None):
            raise ValueError("give the azimuths of both inputs (theta1, theta2) or of neither")
        weight = self.anchor_weight if anchor_weight is None else _check_weight(anchor_weight)
        l_anchor = f_pose.new_zeros(())
        if max(weight, self.anchor_weight) > 0 and theta1 is not None:
            with torch.set_grad_enabled(torch.is_grad_enabled() and weight > 0):
                l_anchor = self.anchor(f_pose, torch.cat([theta1, theta2]))
            if weight > 0:
                total = total + weight * l_anchor
        terms = {
            "recon": float(l_recon.detach()),
            "radius": float(l_radius.detach()),
            "pair": float(l_pair.detach()),
            "anchor": float(l_anchor.detach()),
            "total": float(total.detach()),
        }
        return total, terms
