"""Pose differences between images: :class:`PoseEstimator`, through the orbits a trained OrbitNet generates.

The estimator encodes images (:func:`orbitnet.inputs.prepare_images`), generates their orbits and
compares them with the orbit metric (:mod:`orbitnet.metric`, paper section 3.2, where the sign
convention is explained): every difference is ``theta_test - theta_ref`` in degrees, wrapped into
``(-180, 180]``, positive when the test object is turned counter-clockwise seen from above.
Absolute azimuth is gauged against a reference view of known azimuth (paper section 3.5), by
default the built-in reference car of :mod:`orbitnet.reference`.

Every estimate can come with its confidence (:mod:`orbitnet.confidence`): ``return_confidence=True``
of :meth:`PoseEstimator.difference`, :meth:`~PoseEstimator.absolute` and
:meth:`~PoseEstimator.azimuth`, or :meth:`PoseEstimator.confidence`; calibrated probabilities
where the model file carries a calibration (``orbitnet calibrate``), ``NaN`` otherwise.

The names of the orbit metric, of image preparation and of model loading
(:mod:`orbitnet.checkpoints`) are re-exported here, where they have always been importable.
"""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path
from typing import Optional, Tuple, Union

import numpy as np
import torch
from torch import Tensor

from . import checkpoints
from .checkpoints import (
    DEFAULT_MODEL,
    CheckpointError,
    ModelNotFoundError,
    checkpoint_path,
    load_model,
    read_file,
    torch_device,
)
from .confidence import Calibration, Confidence, confidence_score, uncalibrated, weights_sha256
from .constants import IMAGE_SUFFIXES as IMAGE_SUFFIXES  # re-exported: orbitnet.pose.IMAGE_SUFFIXES
from .inputs import ImageInput, as_background, is_single_image, prepare_images
from .metric import METHODS as METHODS  # re-exported, as each orbit metric name imported `as` itself
from .metric import ORBIT_METRIC_NAMES, OrbitComparison, compare_orbits, wrap_azimuth
from .metric import directed_comparison as directed_comparison
from .metric import fit_sinusoid as fit_sinusoid
from .metric import orbit_distance as orbit_distance
from .metric import orbit_metric as orbit_metric
from .metric import parabolic_peak as parabolic_peak
from .metric import wrap_degrees as wrap_degrees
from .model import OrbitNet, OrbitNetConfig
from .reference import render_reference

__all__ = [
    "DEFAULT_MODEL",
    "ModelNotFoundError",
    "CheckpointError",
    "PoseEstimator",
    *ORBIT_METRIC_NAMES,
    "prepare_images",
    "load_model",
]


class PoseEstimator:
    """Pose differences between images, through the orbits a trained OrbitNet generates.

    Parameters
    ----------
    model : OrbitNet
        A trained orbit generator; only its encoder is used (:meth:`OrbitNet.generate_orbit`).
    device : str, int or torch.device
        Where the model runs: ``"auto"`` (default: CUDA when present), ``"cpu"``, ``"cuda:N"``, ...
    background : float or (3,) sequence
        Behind transparent pixels of RGBA input, see :func:`prepare_images` (default black).
    batch_size : int
        Images encoded per forward pass.
    calibration : Calibration or dict, optional
        The confidence calibration of this model (:mod:`orbitnet.confidence`); ``None``: no
        calibrated confidence (:meth:`confidence` gives ``NaN`` probabilities and the raw score).
        :meth:`from_checkpoint` reads it from the model file.

    Examples
    --------
    >>> est = PoseEstimator.from_checkpoint()               # the shipped model
    >>> est = PoseEstimator.from_checkpoint("runs/cars")    # a training run (its last.pt), or a file
    >>> est.difference("a.png", "b.png")            # theta_b - theta_a, degrees in (-180, 180]
    >>> est.absolute("b.png", reference=("a.png", 30.0))   # theta_b in [0, 360)
    >>> est.azimuth("b.png")                        # against the built-in reference car
    >>> d, conf = est.difference("a.png", "b.png", return_confidence=True)
    >>> conf.confidence, conf.p_flip, conf.likely_flip   # P(error <= 15 deg), P(flip), a warning flag
    """

    def __init__(
        self,
        model: OrbitNet,
        device: Union[str, torch.device] = "auto",
        background=0.0,
        batch_size: int = 256,
        calibration: Union[Calibration, dict, None] = None,
    ):
        if not isinstance(model, OrbitNet):
            raise ValueError(f"model must be an OrbitNet, got {type(model).__name__}")
        if isinstance(batch_size, bool) or not isinstance(batch_size, (int, np.integer)) or batch_size < 1:
            raise ValueError(f"batch_size must be a positive integer, got {batch_size!r}")
        self.device = torch_device(device)
        self.model = model.to(self.device).eval()
        self.background = background
        as_background(background)  # validate now, not at the first image
        self.batch_size = int(batch_size)
        if calibration is not None and not isinstance(calibration, Calibration):
            calibration = Calibration.from_dict(calibration)
        self.calibration: Optional[Calibration] = calibration
        self._references: dict = {}  # elevation -> (view, orbit) of the built-in reference car

    @classmethod
    def from_checkpoint(
        cls, path: Union[str, os.PathLike, None] = None, device: Union[str, torch.device] = "auto", **kwargs
    ) -> "PoseEstimator":
        """An estimator from a training checkpoint; ``None`` loads the model shipped with the package.

        The file's ``"calibration"`` entry (``orbitnet calibrate``) becomes :attr:`calibration`
        when it was fitted for these very weights; a calibration of other weights is ignored
        with a warning. ``calibration=`` in ``kwargs`` overrides the file's.

        Raises
        ------
        ModelNotFoundError
            No such file (or no shipped model yet); the message says how to train one.
        CheckpointError
            An unreadable checkpoint.
        """
        model = load_model(path, device)
        if "calibration" not in kwargs:
            kwargs["calibration"] = _file_calibration(path, model)
        return cls(model, device=device, **kwargs)

    @property
    def config(self) -> OrbitNetConfig:
        return self.model.config

    @property
    def K(self) -> int:
        """Orbit length of the model."""
        return self.model.config.K

    @property
    def image_size(self) -> int:
        return self.model.config.image_size

    def prepare(self, images: ImageInput, premultiplied: bool = True) -> Tuple[Tensor, bool]:
        """Images -> model input ``(N, 3, S, S)`` and whether it was a single image (:func:`prepare_images`)."""
        return prepare_images(images, self.image_size, self.background, premultiplied)

    @torch.no_grad()
    def _f_pose(self, x: Tensor) -> Tensor:
        out = [torch.empty(0, 2)]  # an empty batch gives (0, 2)
        for i in range(0, x.shape[0], self.batch_size):
            _, f_pose = self.model.encode(x[i : i + self.batch_size].to(self.device))
            out.append(f_pose.float().cpu())
        return torch.cat(out)  # (N, 2)

    def f_pose(self, images: ImageInput, premultiplied: bool = True) -> Tensor:
        """Latent poses ``(N, 2)`` of the images (float32, CPU)."""
        return self._f_pose(self.prepare(images, premultiplied)[0])

    def orbits(self, images: ImageInput, premultiplied: bool = True) -> Tensor:
        """The generated orbits of the images.

        Parameters
        ----------
        images : see :func:`prepare_images`
            uint8 ``(N, H, W, 3|4)``, float tensors, files, ...

        Returns
        -------
        Tensor, float32, (N, K, 2)
            Element ``k`` is ``p^k f_pose(image)`` (CPU).
        """
        x, _ = self.prepare(images, premultiplied)
        out = [torch.empty(0, self.K, 2)]  # an empty batch gives (0, K, 2)
        with torch.no_grad():
            for i in range(0, x.shape[0], self.batch_size):
                X = self.model.generate_orbit(x[i : i + self.batch_size].to(self.device))  # (n, K, 2)
                out.append(X.float().cpu())
        return torch.cat(out)  # (N, K, 2)

    def compare(self, a: ImageInput, b: ImageInput, premultiplied: bool = True) -> OrbitComparison:
        """The full comparison of reference images ``a`` with test images ``b`` (``theta_b - theta_a``).

        ``a`` and ``b`` hold the same number of images, or one of them a single image;
        ``premultiplied`` as in :func:`prepare_images` (for RGBA arrays).
        """
        return compare_orbits(self.orbits(a, premultiplied), self.orbits(b, premultiplied), self.K)

    @staticmethod
    def _single(a: ImageInput, b: ImageInput) -> bool:
        return is_single_image(a) and is_single_image(b)

    def confidence_of(self, comparison: OrbitComparison, task: str = "relative") -> Confidence:
        """The confidence of every estimate of ``comparison`` (:mod:`orbitnet.confidence`).

        Parameters
        ----------
        comparison : OrbitComparison
            Of :meth:`compare`, or :func:`compare_orbits` of orbits of this model.
        task : {"relative", "absolute"}
            The calibration's map: two views of a car (``"relative"``), or a view against the
            built-in reference car (``"absolute"``, as :meth:`azimuth`).

        Returns
        -------
        Confidence
            Arrays ``(N,)``: calibrated ``P(error <= 15 deg)`` (``confidence``), ``P(flip)``,
            ``likely_flip`` and the raw ``score``; ``NaN`` probabilities (``calibrated=False``)
            when the model carries no calibration.
        """
        score = confidence_score(comparison.amplitude, comparison.K)
        if self.calibration is None:
            return uncalibrated(score, task)
        return self.calibration.predict(score, task)

    def confidence(self, a: ImageInput, b: ImageInput, premultiplied: bool = True) -> Confidence:
        """The confidence of :meth:`difference` ``(a, b)``, without changing what it returns.

        Returns
        -------
        Confidence
            Floats for two single images, else arrays ``(N,)`` (:meth:`confidence_of`).
        """
        conf = self.confidence_of(self.compare(a, b, premultiplied), "relative")
        return conf.single() if self._single(a, b) else conf

    def difference(
        self,
        a: ImageInput,
        b: ImageInput,
        method: str = "fourier",
        premultiplied: bool = True,
        return_confidence: bool = False,
    ):
        """Signed pose difference ``theta_b - theta_a`` in degrees, in ``(-180, 180]``.

        Positive when ``b``'s object is turned counter-clockwise (seen from above) from ``a``'s.

        Parameters
        ----------
        a, b : images (see :func:`prepare_images`)
            Reference and test; one single image may face a batch.
        method : {"fourier", "bin", "parabolic"}
            ``"bin"`` is the paper's estimate (a multiple of ``360 / K``); ``"fourier"`` (default)
            the sub-bin peak of the least-squares sinusoid through the orbit metric;
            ``"parabolic"`` parabolic interpolation of its peak.
        premultiplied : bool
            Whether RGBA arrays hold premultiplied colour (:func:`prepare_images`; default, as
            the renderer returns them).
        return_confidence : bool
            Also return the estimates' :class:`~orbitnet.confidence.Confidence` (task
            ``"relative"``); the differences are the same either way.

        Returns
        -------
        float for two single images, else ndarray (N,)
            With ``return_confidence``: ``(difference, Confidence)``.
        """
        c = self.compare(a, b, premultiplied)
        d = c.estimate(method).numpy().astype(np.float64)
        return self._result(d, c, "relative", self._single(a, b), return_confidence)

    def _result(self, values: np.ndarray, c: OrbitComparison, task: str, single: bool, with_confidence: bool):
        out = float(values[0]) if single else values
        if not with_confidence:
            return out
        conf = self.confidence_of(c, task)
        return out, (conf.single() if single else conf)

    def absolute(
        self,
        image: ImageInput,
        reference: Tuple[ImageInput, float],
        method: str = "fourier",
        premultiplied: bool = True,
        return_confidence: bool = False,
    ):
        """Absolute azimuth gauged against a reference view of known azimuth (paper section 3.5).

        Parameters
        ----------
        image : images
        reference : (ref_image, ref_theta)
            A view (typically synthetic) and its azimuth in degrees.
        method, premultiplied : as in :meth:`difference`
        return_confidence : bool
            Also return the :class:`~orbitnet.confidence.Confidence`, of task ``"relative"``
            (a view against another view, as :meth:`difference`).

        Returns
        -------
        float for a single image, else ndarray (N,)
            ``(ref_theta + difference(ref_image, image)) mod 360``, in ``[0, 360)``; with
            ``return_confidence``: ``(azimuth, Confidence)``.
        """
        try:
            ref_image, ref_theta = reference
            ref_theta = float(ref_theta)
        except (TypeError, ValueError):
            raise ValueError("reference must be a pair (ref_image, ref_theta in degrees)") from None
        if not math.isfinite(ref_theta):
            raise ValueError(f"reference: ref_theta must be a finite angle in degrees, got {ref_theta}")
        c = self.compare(ref_image, image, premultiplied)
        theta = wrap_azimuth(ref_theta + c.estimate(method).numpy().astype(np.float64))
        return self._result(np.atleast_1d(theta), c, "relative", self._single(ref_image, image), return_confidence)

    def reference(self, elevation: float = 10.0, renderer=None) -> Tuple[Tensor, Tensor]:
        """The built-in reference car at azimuth 0: its view and its orbit.

        The reference is :func:`orbitnet.meshes.procedural_car` of
        :data:`orbitnet.reference.REFERENCE_CAR_SEED` on black, the synthetic reference that
        ``orbitnet eval`` gauges absolute pose against. Rendered once per elevation (in this
        process: a GL context is created for it) and kept.

        Parameters
        ----------
        elevation : float
            Camera elevation of the reference view in degrees, within [-90, 90]; best near the
            elevation of the images it gauges (the network's training range is -10..50).
        renderer : orbitnet.render.Renderer, optional
            Renders the view (of the model's image size); default: a new one, GL backend "auto".

        Returns
        -------
        view : Tensor, float32, (1, 3, S, S) in [0, 1]
        orbit : Tensor, float32, (1, K, 2)
        """
        elevation = float(elevation)
        if not (math.isfinite(elevation) and -90.0 <= elevation <= 90.0):
            raise ValueError(f"elevation must be within [-90, 90] degrees, got {elevation}")
        if elevation not in self._references:
            from .render import Renderer  # the compiled renderer only when a reference is needed

            if renderer is None:
                renderer = Renderer(size=self.image_size)  # freed on return, its GL context with it
            elif renderer.size != self.image_size:
                raise ValueError(
                    f"renderer: renders {renderer.size}x{renderer.size} views, the model "
                    f"needs {self.image_size}x{self.image_size}"
                )
            view, _ = render_reference(renderer, elevations=[elevation])  # (1, 3, S, S)
            self._references[elevation] = (view, self.orbits(view))
        return self._references[elevation]

    def azimuth(
        self,
        images: ImageInput,
        elevation: float = 10.0,
        method: str = "fourier",
        premultiplied: bool = True,
        renderer=None,
        return_confidence: bool = False,
    ):
        """Absolute azimuth of car images, gauged against the built-in reference car.

        The paper's absolute pose (section 3.5) with a synthetic reference of known pose: the
        directed comparison of :meth:`reference` (the reference car at azimuth 0) with
        each image's orbit. Azimuth 0: the camera faces the car's front; 90: it sees the car's
        right side (the object turned counter-clockwise seen from above).

        Parameters
        ----------
        images : images (see :func:`prepare_images`)
        elevation : float
            Elevation of the reference view in degrees (default 10).
        method, premultiplied : as in :meth:`difference`
        renderer : as in :meth:`reference`
        return_confidence : bool
            Also return the :class:`~orbitnet.confidence.Confidence` (task ``"absolute"``: the
            calibration's map for views against the built-in reference car); the azimuths are
            the same either way.

        Returns
        -------
        float for a single image, else ndarray (N,), degrees in ``[0, 360)``
            With ``return_confidence``: ``(azimuth, Confidence)``.
        """
        c = compare_orbits(self.reference(elevation, renderer)[1], self.orbits(images, premultiplied), self.K)
        theta = wrap_azimuth(c.estimate(method).numpy().astype(np.float64))
        return self._result(np.atleast_1d(theta), c, "absolute", is_single_image(images), return_confidence)

    def metric_curve(self, a: ImageInput, b: ImageInput, premultiplied: bool = True) -> np.ndarray:
        """The orbit metric ``M(delta)``, ``delta = 0..K-1``: ``(K,)`` for two images, else ``(N, K)``."""
        curve = self.compare(a, b, premultiplied).curve.numpy()
        return curve[0] if self._single(a, b) else curve


def _file_calibration(path: Union[str, os.PathLike, None], model: OrbitNet) -> Optional[Calibration]:
    """The ``"calibration"`` entry of the model file at ``path`` (``None``: the shipped model), when
    it was fitted for ``model``'s weights; None when there is none (or, with a warning, when it
    belongs to other weights)."""
    p = Path(checkpoints.DEFAULT_MODEL) if path is None else checkpoint_path(path)  # as load_model reads it
    state = read_file(p)
    entry = state.get("calibration") if isinstance(state, dict) else None
    if entry is None:
        return None
    try:
        calibration = Calibration.from_dict(entry, where=f"{os.fspath(p)}: calibration")
    except ValueError as e:
        raise CheckpointError(str(e)) from None
    if calibration.weights != weights_sha256(model.state_dict()):
        warnings.warn(
            f"{os.fspath(p)}: its calibration was fitted for other weights (weights_sha256 "
            f"{str(calibration.weights)[:12]}...): the confidence is uncalibrated; run `orbitnet calibrate` "
            "on this model",
            RuntimeWarning,
            stacklevel=3,
        )
        return None
    return calibration
