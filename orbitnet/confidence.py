"""Confidence of pose estimates: a score from the orbit metric, calibrated on the validation families.

The score
---------
OrbitNet's orbits are closed-form (element ``k`` is ``p^k f_pose``), so the orbit metric of two
orbits is an exact sinusoid ``M(delta) = A cos(delta d - phi)`` (:mod:`orbitnet.metric`) whose
amplitude is ``A = K |f_pose(a)| |f_pose(b)|``: its peak-to-second-peak and peak-to-opposite
ratios are the same for every pair, and the amplitude per orbit step, the product of the two
pose-unit norms, is all the metric says about how certain a comparison is. The score is

    score = log(A / K) = log |f_pose(a)| + log |f_pose(b)|        (:func:`confidence_score`)

(a short pose unit, near the centre of the orbit circle, is an uncertain view).

The calibration
---------------
A raw score is no probability. :class:`Calibration` maps it, per task (``"relative"``: two views
of one car; ``"absolute"``: a view against the built-in synthetic reference car), to two
frequencies observed on renders of the validation families of the split file
(``orbitnet calibrate``): ``P(error <= 15 deg)`` (the *confidence*) and ``P(error > 165 deg)``
(a *front/back flip*), each a monotone step-wise linear map fitted by isotonic regression on
equal-count bins of the score (:func:`fit_isotonic`): non-decreasing for the confidence,
non-increasing for the flips. An estimate is a *likely flip* when ``P(flip) >= P(error <= 15)``:
the opposite direction is at least as likely as an estimate within 15 degrees.

A calibration is plain data (floats, lists, strings) stored under ``"calibration"`` in a model
file, with the SHA-256 of the weights it was fitted for (:func:`weights_sha256`), the split's
hash, the background pool and the date. Without one, :meth:`Calibration.predict`'s counterpart
:func:`uncalibrated` gives ``NaN`` probabilities, ``calibrated=False`` and the raw score, which
still ranks estimates (the risk-coverage curves of ``orbitnet eval``, :func:`risk_coverage`).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from typing import Any, Dict, Mapping, Optional, Sequence

import numpy as np

from .metric import angular_error, as_angles, bin_index

__all__ = [
    "CALIBRATION_FORMAT",
    "TASKS",
    "ACCURATE_DEG",
    "FLIP_DEG",
    "COVERAGES",
    "confidence_score",
    "fit_isotonic",
    "isotonic_predict",
    "weights_sha256",
    "Confidence",
    "Calibration",
    "uncalibrated",
    "fit_calibration",
    "reliability",
    "risk_coverage",
]

#: Identifies a calibration entry of a model file (and its layout version).
CALIBRATION_FORMAT = "orbitnet-calibration/1"
#: The tasks a calibration has a map for.
TASKS = ("relative", "absolute")
#: An estimate is *accurate* within this many degrees (the confidence is P(error <= ACCURATE_DEG)).
ACCURATE_DEG = 15.0
#: An error beyond this many degrees is a front/back flip (the "opposite" error mode).
FLIP_DEG = 165.0
#: The coverages of the risk-coverage table: the most confident 50, 80 and 100 %.
COVERAGES = (0.5, 0.8, 1.0)

_FLOOR = 1e-12  # A / K below this (a latent pose at the origin) scores as log(1e-12)


def confidence_score(amplitude, K: int) -> np.ndarray:
    """The score of comparisons: ``log(A / K)``, ``A`` the orbit metric's amplitude.

    Parameters
    ----------
    amplitude : Tensor or array (N,)
        :attr:`orbitnet.metric.OrbitComparison.amplitude`.
    K : int
        Orbit length.

    Returns
    -------
    ndarray, float64, (N,)
        ``log |f_pose(a)| + log |f_pose(b)|`` for closed-form orbits; at least ``log(1e-12)``.
    """
    a = amplitude.detach().cpu().numpy() if hasattr(amplitude, "detach") else np.asarray(amplitude)
    a = np.asarray(a, dtype=np.float64).reshape(-1)
    return np.log(np.maximum(a / float(K), _FLOOR))


def _pav(y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Weighted pool-adjacent-violators: the non-decreasing sequence nearest ``y`` (weights ``w``)."""
    values, weights, sizes = [], [], []
    for yi, wi in zip(y.tolist(), w.tolist()):
        values.append(yi)
        weights.append(wi)
        sizes.append(1)
        while len(values) > 1 and values[-2] > values[-1]:
            v, wt, n = values.pop(), weights.pop(), sizes.pop()
            total = weights[-1] + wt
            values[-1] = (values[-1] * weights[-1] + v * wt) / total
            weights[-1], sizes[-1] = total, sizes[-1] + n
    return np.repeat(values, sizes)


def fit_isotonic(score, outcome, *, increasing: bool = True, bins: int = 20) -> Dict[str, Any]:
    """A monotone map from scores to the frequency of a binary outcome.

    The samples are sorted by score and cut into ``bins`` equal-count bins; each bin's frequency
    (smoothed, ``(k + 0.5) / (n + 1)``, so never exactly 0 or 1) is made monotone by weighted
    isotonic regression (pool adjacent violators), and the knots are the bins' mean scores.

    Parameters
    ----------
    score : array (N,)
        Finite scores.
    outcome : array (N,) of bool or 0/1
    increasing : bool
        Non-decreasing in the score (default), else non-increasing.
    bins : int
        At most this many knots (fewer when ``N`` is smaller, or scores tie).

    Returns
    -------
    dict
        ``{"x": [...], "y": [...], "increasing": bool, "n": int}``: plain floats, ``x``
        strictly increasing, ``y`` monotone within (0, 1); :func:`isotonic_predict` reads it.
    """
    s = np.asarray(score, dtype=np.float64).reshape(-1)
    y = np.asarray(outcome, dtype=np.float64).reshape(-1)
    if s.size != y.size or s.size == 0:
        raise ValueError(f"score and outcome must be non-empty and of one length, got {s.size} and {y.size}")
    if not np.all(np.isfinite(s)):
        raise ValueError("score must be finite")
    if not np.all((y == 0) | (y == 1)):
        raise ValueError("outcome must be booleans (or 0/1)")
    if isinstance(bins, bool) or not isinstance(bins, (int, np.integer)) or bins < 1:
        raise ValueError(f"bins must be a positive integer, got {bins!r}")
    order = np.argsort(s, kind="stable")
    chunks = [c for c in np.array_split(order, min(int(bins), s.size)) if c.size]
    xs, ks, ns = [], [], []
    for c in chunks:  # bins of equal score (ties) merge into one knot
        x = float(s[c].mean())
        if xs and x <= xs[-1]:
            ks[-1] += float(y[c].sum())
            ns[-1] += c.size
            xs[-1] = float((xs[-1] * (ns[-1] - c.size) + x * c.size) / ns[-1])
            continue
        xs.append(x)
        ks.append(float(y[c].sum()))
        ns.append(c.size)
    k, n = np.asarray(ks), np.asarray(ns, dtype=np.float64)
    freq = (k + 0.5) / (n + 1.0)
    fitted = _pav(freq, n) if increasing else -_pav(-freq, n)
    return {
        "x": [float(v) for v in xs],
        "y": [float(v) for v in fitted],
        "increasing": bool(increasing),
        "n": int(s.size),
    }


def isotonic_predict(curve: Mapping[str, Any], score) -> np.ndarray:
    """A :func:`fit_isotonic` map at ``score``: linear between knots, constant beyond the ends.

    Returns
    -------
    ndarray, float64, (N,)
        Monotone in the score, within the range of the knots' values.
    """
    s = np.asarray(score, dtype=np.float64).reshape(-1)
    return np.interp(s, np.asarray(curve["x"], np.float64), np.asarray(curve["y"], np.float64))


def weights_sha256(state_dict: Mapping[str, Any]) -> str:
    """SHA-256 of a model's weights: every tensor's name, dtype, shape and bytes, in name order.

    The same for a model in memory (``model.state_dict()``) and for the state dict of its file.
    """
    h = hashlib.sha256()
    for name in sorted(state_dict):
        t = state_dict[name].detach().cpu().contiguous()
        h.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
        h.update(t.numpy().tobytes())
    return h.hexdigest()


@dataclass
class Confidence:
    """How far to trust N estimates (see the module docstring).

    Attributes
    ----------
    confidence : ndarray (N,) or float
        Calibrated ``P(error <= 15 deg)``; ``NaN`` when the model carries no calibration.
    p_flip : ndarray (N,) or float
        Calibrated ``P(error > 165 deg)``, a front/back flip; ``NaN`` without a calibration.
    likely_flip : ndarray of bool (N,) or bool
        ``p_flip >= confidence``: the opposite direction is at least as likely; always False
        without a calibration.
    score : ndarray (N,) or float
        The raw score ``log(A / K)`` (:func:`confidence_score`), calibrated or not.
    calibrated : bool
        Whether the probabilities come from a calibration.
    task : str
        ``"relative"`` or ``"absolute"``: which map of the calibration was used.
    """

    confidence: Any
    p_flip: Any
    likely_flip: Any
    score: Any
    calibrated: bool
    task: str

    def single(self) -> "Confidence":
        """The same for one estimate: floats and a bool instead of arrays of one."""
        return Confidence(
            float(self.confidence[0]),
            float(self.p_flip[0]),
            bool(self.likely_flip[0]),
            float(self.score[0]),
            self.calibrated,
            self.task,
        )


def _check_task(task: str) -> str:
    if task not in TASKS:
        raise ValueError(f"task must be one of {', '.join(TASKS)}, got {task!r}")
    return task


def uncalibrated(score, task: str) -> Confidence:
    """The :class:`Confidence` of a model without calibration: the score, ``NaN`` probabilities."""
    s = np.asarray(score, dtype=np.float64).reshape(-1)
    nan = np.full(s.shape, np.nan)
    return Confidence(nan, nan.copy(), np.zeros(s.shape, bool), s, False, _check_task(task))


def _check_curve(curve: Any, where: str) -> Dict[str, Any]:
    try:
        x = [float(v) for v in curve["x"]]
        y = [float(v) for v in curve["y"]]
    except (TypeError, KeyError, ValueError):
        raise ValueError(f"{where}: needs lists 'x' and 'y' of numbers") from None
    ok = len(x) == len(y) >= 1 and all(map(math.isfinite, x + y)) and all(0.0 <= v <= 1.0 for v in y)
    if not ok or any(b <= a for a, b in zip(x, x[1:])):
        raise ValueError(f"{where}: 'x' must increase strictly and 'y' hold as many probabilities in [0, 1]")
    return {**dict(curve), "x": x, "y": y}


@dataclass
class Calibration:
    """Maps from the score to calibrated probabilities, per task, with their provenance.

    Attributes
    ----------
    maps : dict
        ``{task: {"accurate": curve, "flip": curve, ...}}``, curves of :func:`fit_isotonic`.
    provenance : dict
        Plain values: ``weights_sha256``, the split's name and hash, the meshes and families, the
        background pool, elevations, views, seed, date, ``orbitnet_version``, reliability tables.
    """

    maps: Dict[str, Dict[str, Any]]
    provenance: Dict[str, Any] = field(default_factory=dict)

    def predict(self, score, task: str) -> Confidence:
        """The :class:`Confidence` of scores (:func:`confidence_score`) for ``task``."""
        _check_task(task)
        if task not in self.maps:
            raise ValueError(f"the calibration has no map for task {task!r} (it has {', '.join(self.maps)})")
        s = np.asarray(score, dtype=np.float64).reshape(-1)
        p = isotonic_predict(self.maps[task]["accurate"], s)
        q = isotonic_predict(self.maps[task]["flip"], s)
        return Confidence(p, q, q >= p, s, True, task)

    @property
    def weights(self) -> Optional[str]:
        """The SHA-256 of the weights it was fitted for (:func:`weights_sha256`), if recorded."""
        return self.provenance.get("weights_sha256")

    def to_dict(self) -> Dict[str, Any]:
        """Plain data for a model file's ``"calibration"`` entry (read back by :meth:`from_dict`)."""
        return {"format": CALIBRATION_FORMAT, "maps": self.maps, **self.provenance}

    @classmethod
    def from_dict(cls, d: Any, where: str = "calibration") -> "Calibration":
        """Read a model file's ``"calibration"`` entry; ``ValueError`` naming ``where`` if malformed."""
        if not isinstance(d, Mapping) or d.get("format") != CALIBRATION_FORMAT:
            raise ValueError(f"{where}: not an orbitnet calibration (format {CALIBRATION_FORMAT})")
        maps = d.get("maps")
        if not isinstance(maps, Mapping) or not maps or any(t not in TASKS for t in maps):
            raise ValueError(f"{where}: 'maps' must map tasks ({', '.join(TASKS)}) to their curves")
        checked = {}
        for task, m in maps.items():
            if not isinstance(m, Mapping):
                raise ValueError(f"{where}: maps[{task!r}] must be a mapping")
            checked[task] = {
                **dict(m),
                **{o: _check_curve(m.get(o), f"{where}: maps[{task!r}][{o!r}]") for o in ("accurate", "flip")},
            }
        provenance = {k: v for k, v in d.items() if k not in ("format", "maps")}
        return cls(checked, provenance)


def reliability(predicted, outcome, bins: int = 10) -> list:
    """Predicted against observed frequency, in equal-count bins of the prediction.

    Returns
    -------
    list of dict
        ``{"n", "predicted", "observed"}`` per bin (mean prediction, observed frequency).
    """
    p = np.asarray(predicted, np.float64).reshape(-1)
    y = np.asarray(outcome, np.float64).reshape(-1)
    if p.size != y.size:
        raise ValueError(f"predicted and outcome must have one length, got {p.size} and {y.size}")
    order = np.argsort(p, kind="stable")
    return [
        {"n": int(c.size), "predicted": float(p[c].mean()), "observed": float(y[c].mean())}
        for c in np.array_split(order, min(bins, max(p.size, 1)))
        if c.size
    ]


def fit_calibration(samples: Mapping[str, Mapping[str, Any]], bins: int = 20, **provenance) -> Calibration:
    """Fit the maps of every task from scored estimates with known truth.

    Parameters
    ----------
    samples : mapping task -> {"score": (N,), "error": (N,)}
        Scores (:func:`confidence_score`) and circular errors in degrees of the same estimates.
    bins : int
        Knots per map (:func:`fit_isotonic`).
    **provenance
        Plain values recorded with it (:attr:`Calibration.provenance`).

    Returns
    -------
    Calibration
        With ``reliability`` (predicted against observed on the fitting samples) and the base
        rates of each task in its maps.
    """
    maps = {}
    for task, data in samples.items():
        _check_task(task)
        s = np.asarray(data["score"], np.float64).reshape(-1)
        err = as_angles(data["error"], f"samples[{task!r}]['error']")
        if err.size != s.size:
            raise ValueError(f"samples[{task!r}]: score and error must have one length, got {s.size} and {err.size}")
        ok, flip = err <= ACCURATE_DEG, err > FLIP_DEG
        acc = fit_isotonic(s, ok, increasing=True, bins=bins)
        maps[task] = {
            "accurate": acc,
            "flip": fit_isotonic(s, flip, increasing=False, bins=bins),
            "n": int(s.size),
            "accurate_rate": float(ok.mean()),
            "flip_rate": float(flip.mean()),
            "reliability": reliability(isotonic_predict(acc, s), ok),
        }
    if not maps:
        raise ValueError("samples: no task to calibrate")
    thresholds = {"accurate_deg": ACCURATE_DEG, "flip_deg": FLIP_DEG}
    return Calibration(maps, {"thresholds": thresholds, **provenance})


def risk_coverage(pred, true, rank, coverages: Sequence[float] = COVERAGES, confidence=None) -> list:
    """Accuracy of the most confident estimates, at each coverage.

    Parameters
    ----------
    pred, true : array (N,)
        Estimated and true angles, degrees.
    rank : array (N,)
        Higher is more confident (the score, or the calibrated confidence); ties keep input order.
    coverages : sequence of float in (0, 1]
        Shares of the estimates kept, the most confident first.
    confidence : array (N,), optional
        Calibrated confidences: each row then says the lowest one kept.

    Returns
    -------
    list of dict
        ``{"coverage", "n", "accuracy_36", "within_5", "opposite"[, "min_confidence"]}`` per
        coverage (``opposite``: flips, error > 165 deg).
    """
    p, t = as_angles(pred, "pred"), as_angles(true, "true")
    r = np.asarray(rank, np.float64).reshape(-1)
    if not (p.size == t.size == r.size) or p.size == 0:
        raise ValueError(f"pred, true and rank must be non-empty and of one length, got {p.size}, {t.size}, {r.size}")
    order = np.argsort(-r, kind="stable")
    err = angular_error(p, t)
    hit36 = bin_index(p, 36) == bin_index(t, 36)
    rows = []
    for c in coverages:
        c = float(c)
        if not 0.0 < c <= 1.0:
            raise ValueError(f"coverages must lie in (0, 1], got {c}")
        keep = order[: max(1, int(round(c * p.size)))]
        row = {
            "coverage": c,
            "n": int(keep.size),
            "accuracy_36": float(hit36[keep].mean()),
            "within_5": float((err[keep] <= 5.0).mean()),
            "opposite": float((err[keep] > FLIP_DEG).mean()),
        }
        if confidence is not None:
            row["min_confidence"] = float(np.min(np.asarray(confidence, np.float64).reshape(-1)[keep]))
        rows.append(row)
    return rows
