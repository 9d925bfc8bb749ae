"""Reports of pose estimates: the metrics of :mod:`orbitnet.evaluate`, their text tables, and the
result of an evaluation (:class:`MeshEvaluation`) with its reports per mesh."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Mapping, Sequence

import numpy as np

from ..confidence import ACCURATE_DEG, COVERAGES, FLIP_DEG, reliability, risk_coverage, uncalibrated
from ..metric import METHODS, angular_error, as_angles, bin_index
from ..stats import Interval, bootstrap_ci

__all__ = [
    "REPORT_KEYS",
    "HEADLINE_KEYS",
    "TASK_LABELS",
    "bin_accuracy",
    "pose_report",
    "headline_intervals",
    "format_reports",
    "format_intervals",
    "format_risk_coverage",
    "short_labels",
    "MeshEvaluation",
]

#: The keys of :func:`pose_report`, in table order.
REPORT_KEYS = (
    "n",
    "accuracy_36",
    "within_5",
    "accuracy_24",
    "within_30",
    "median_error",
    "mean_error",
    "accurate",
    "nearby",
    "other",
    "opposite",
)


#: The headline figures, each with a bootstrap interval over cars (:func:`headline_intervals`).
HEADLINE_KEYS = ("accuracy_36", "within_5", "within_30", "median_error", "opposite")

#: What each task measures, as the reports label it: the paper's metric (absolute pose) first.
TASK_LABELS = {"absolute": "absolute (vs the synthetic reference)", "relative": "relative (pairs of views)"}


def bin_accuracy(pred, true, bins: int) -> float:
    """Fraction of estimates in the same viewpoint bin as the truth (:func:`bin_index`)."""
    p, t = as_angles(pred, "pred"), as_angles(true, "true")
    if p.shape != t.shape:
        raise ValueError(f"pred and true must have the same length, got {p.size} and {t.size}")
    if p.size == 0:
        raise ValueError("no estimates to evaluate")
    return float(np.mean(bin_index(p, bins) == bin_index(t, bins)))


def pose_report(pred, true) -> Dict[str, float]:
    """All the metrics of the module docstring for one set of estimates.

    Parameters
    ----------
    pred, true : array-like (N,)
        Predicted and true angles (absolute azimuths or signed differences), degrees.

    Returns
    -------
    dict
        JSON-able: ``n`` (int) and the :data:`REPORT_KEYS` fractions in [0, 1] and errors in degrees.
    """
    p, t = as_angles(pred, "pred"), as_angles(true, "true")
    if p.shape != t.shape:
        raise ValueError(f"pred and true must have the same length, got {p.size} and {t.size}")
    if p.size == 0:
        raise ValueError("no estimates to evaluate")
    err = angular_error(p, t)
    return {
        "n": int(p.size),
        "accuracy_36": bin_accuracy(p, t, 36),
        "within_5": float(np.mean(err <= 5.0)),
        "accuracy_24": bin_accuracy(p, t, 24),
        "within_30": float(np.mean(err <= 30.0)),
        "median_error": float(np.median(err)),
        "mean_error": float(np.mean(err)),
        "accurate": float(np.mean(err < 15.0)),
        "nearby": float(np.mean((err >= 15.0) & (err <= 30.0))),
        "other": float(np.mean((err > 30.0) & (err <= 165.0))),
        "opposite": float(np.mean(err > 165.0)),
    }


def headline_intervals(
    pred, true, groups, *, n_resamples: int = 2000, level: float = 0.95, seed: int = 0
) -> Dict[str, Interval]:
    """The :data:`HEADLINE_KEYS` of :func:`pose_report`, each with its bootstrap interval over
    ``groups`` (cars: :func:`orbitnet.stats.bootstrap_ci` resamples whole cars, not pairs).

    Parameters
    ----------
    pred, true : array-like (N,)
        Estimated and true angles, degrees.
    groups : array-like (N,)
        The car of each estimate (any labels).

    Returns
    -------
    dict
        key -> :class:`orbitnet.stats.Interval`; fractions in [0, 1], the median in degrees.
    """
    p, t = as_angles(pred, "pred"), as_angles(true, "true")
    if p.shape != t.shape:
        raise ValueError(f"pred and true must have the same length, got {p.size} and {t.size}")
    err = angular_error(p, t)
    per_item = {
        "accuracy_36": (bin_index(p, 36) == bin_index(t, 36)).astype(np.float64),
        "within_5": (err <= 5.0).astype(np.float64),
        "within_30": (err <= 30.0).astype(np.float64),
        "opposite": (err > 165.0).astype(np.float64),
    }
    g = np.asarray(groups)
    kw = dict(n_resamples=n_resamples, level=level, seed=seed)
    out = {k: bootstrap_ci(v, g, **kw) for k, v in per_item.items()}
    out["median_error"] = bootstrap_ci(err, g, np.median, **kw)
    return {k: out[k] for k in HEADLINE_KEYS}


_HEADERS = {
    "n": "n",
    "accuracy_36": "acc-36",
    "within_5": "<=5°",
    "accuracy_24": "acc-24",
    "within_30": "<=30°",
    "median_error": "median°",
    "mean_error": "mean°",
    "accurate": "<15°",
    "nearby": "nearby",
    "other": "other",
    "opposite": "opposite",
}


def format_reports(reports: Mapping[str, Mapping[str, float]], label: str = "estimate") -> str:
    """A text table, one row per named report (fractions as percentages, errors in degrees).

    Parameters
    ----------
    reports : mapping name -> :func:`pose_report` dict
        Nested mappings (``{"relative": {"bin": r, ...}}``) are flattened to ``relative/bin``.
    label : str
        Heading of the first column.
    """
    flat: Dict[str, Mapping[str, float]] = {}

    def walk(prefix: str, m: Mapping) -> None:
        for k, v in m.items():
            name = f"{prefix}/{k}" if prefix else str(k)
            if isinstance(v, Mapping) and "n" in v:
                flat[name] = v
            elif isinstance(v, Mapping):
                walk(name, v)

    walk("", reports)
    if not flat:
        raise ValueError("no reports to format")
    width = max(len(label), *(len(k) for k in flat))
    cols = [k for k in REPORT_KEYS]
    head = f"{label:<{width}}" + "".join(f" {_HEADERS[c]:>8}" for c in cols)
    lines = [head, "-" * len(head)]
    for name, r in flat.items():
        cells = []
        for c in cols:
            v = r[c]
            if c == "n":
                cells.append(f" {int(v):>8d}")
            elif c.endswith("_error"):
                cells.append(f" {v:>8.2f}")
            else:
                cells.append(f" {100.0 * v:>7.1f}%")
        lines.append(f"{name:<{width}}" + "".join(cells))
    return "\n".join(lines)


def format_intervals(intervals: Mapping[str, Mapping[str, Interval]], label: str = "estimate") -> str:
    """A text table of :func:`headline_intervals` results, one row per name: ``34.6 [28.1, 41.0]``
    (percentages; the median error in degrees)."""
    if not intervals:
        raise ValueError("no intervals to format")
    cells = {
        name: [iv[k].format(".1f", 1.0 if k.endswith("_error") else 100.0) for k in HEADLINE_KEYS]
        for name, iv in intervals.items()
    }
    width = max(len(label), *(len(k) for k in cells))
    col = max(20, *(len(c) for row in cells.values() for c in row))
    head = f"{label:<{width}}" + "".join(f"  {_HEADERS[k]:>{col}}" for k in HEADLINE_KEYS)
    lines = [head, "-" * len(head)]
    lines += [f"{name:<{width}}" + "".join(f"  {c:>{col}}" for c in row) for name, row in cells.items()]
    return "\n".join(lines)


@dataclass
class MeshEvaluation:
    """Result of :func:`orbitnet.evaluate.evaluate_meshes` and :func:`orbitnet.evaluate.evaluate_dataset`.

    Attributes
    ----------
    reports : dict
        ``{"relative": {"bin": report, "fourier": report, "parabolic": report},
        "absolute": {...}}`` (:func:`pose_report` dicts).
    protocol : dict
        What was measured: meshes, elevations, views per orbit, pairs, backgrounds, reference, K,
        seed, renderer.
    relative, absolute : dict
        Per-sample arrays (see :func:`orbitnet.evaluate.evaluate_orbits`) plus ``mesh`` and ``elevation`` of
        each sample.
    views : dict
        For the orbit plot: ``images`` uint8 (V, H, W, 3), the model inputs of one mesh at one
        elevation, their ``f_pose`` (V, 2) and ``azimuths`` (V,), and ``mesh``, ``elevation``.
    intervals : dict
        ``{task: {estimate: {key: Interval}}}`` (:func:`headline_intervals`) after
        :meth:`add_intervals`; empty before.
    confidence : dict
        After :meth:`add_confidence`: whether it is calibrated, the risk-coverage rows of each
        task and estimate, and (calibrated) predicted against observed; empty before.
    """

    reports: Dict[str, Dict[str, Dict[str, float]]]
    protocol: Dict[str, Any]
    relative: Dict[str, np.ndarray]
    absolute: Dict[str, np.ndarray]
    views: Dict[str, Any] = field(default_factory=dict)
    intervals: Dict[str, Dict[str, Dict[str, Interval]]] = field(default_factory=dict)
    confidence: Dict[str, Any] = field(default_factory=dict)

    def add_confidence(self, calibration=None, coverages: Sequence[float] = COVERAGES):
        """The confidence of every estimate (:mod:`orbitnet.confidence`) and each task's risk-coverage.

        Adds ``confidence``, ``p_flip`` and ``likely_flip`` to the per-sample arrays of each task
        (from their ``score``), and sets :attr:`confidence`: ``calibrated``, ``ranked_by``,
        ``risk_coverage`` (``{task: {estimate: rows}}``, :func:`orbitnet.confidence.risk_coverage`:
        the estimates ranked by their score, which the calibrated confidence only relabels) and,
        calibrated, ``reliability`` (predicted against observed, Fourier estimate) and the
        calibration's provenance. Returns ``self``.
        """
        summary: Dict[str, Any] = {
            "calibrated": calibration is not None,
            "ranked_by": "score log(A/K) (the calibrated confidence is monotone in it)",
            "risk_coverage": {},
        }
        if calibration is not None:
            summary["calibration"] = {k: v for k, v in calibration.provenance.items() if k not in ("meshes",)}
            summary["reliability"] = {}
        for task, data in (("absolute", self.absolute), ("relative", self.relative)):
            if not data or "score" not in data:
                continue
            known = calibration is not None and task in calibration.maps
            conf = calibration.predict(data["score"], task) if known else uncalibrated(data["score"], task)
            data.update(confidence=conf.confidence, p_flip=conf.p_flip, likely_flip=conf.likely_flip)
            kept = conf.confidence if known else None
            summary["risk_coverage"][task] = {
                m: risk_coverage(data[m], data["true"], data["score"], coverages, kept) for m in METHODS
            }
            if known:
                summary["reliability"][task] = _reliability(conf, angular_error(data["fourier"], data["true"]))
        self.confidence = summary
        return self

    def add_intervals(self, cars: Sequence[str], unit: str = "cars", *, n_resamples: int = 2000, seed: int = 0):
        """Bootstrap intervals over cars of every headline figure (:func:`headline_intervals`),
        for every task and estimate; ``cars[m]`` is the car of mesh ``m`` of ``protocol["meshes"]``
        (meshes of one body family share a car). Recorded in :attr:`intervals` and
        ``protocol["intervals"]``; returns ``self``."""
        cars = np.asarray([str(c) for c in cars])
        if cars.size != len(self.protocol["meshes"]):
            raise ValueError(f"cars must name the car of each of the {len(self.protocol['meshes'])} meshes")
        used = set()
        for task, data in (("absolute", self.absolute), ("relative", self.relative)):
            if not data or "mesh" not in data:
                continue
            groups = cars[np.asarray(data["mesh"], dtype=np.int64)]
            used.update(groups.tolist())
            self.intervals[task] = {
                m: headline_intervals(data[m], data["true"], groups, n_resamples=n_resamples, seed=seed)
                for m in METHODS
            }
        self.protocol["intervals"] = {
            "level": 0.95,
            "method": "percentile bootstrap over cars (whole cars resampled with replacement)",
            "cars": len(used),
            "unit": unit,
            "resamples": int(n_resamples),
            "seed": int(seed),
        }
        return self

    def headline_table(self, estimates: Sequence[str] = ("bin", "fourier")) -> str:
        """The headline figures with their intervals, absolute pose (the paper's metric) first, and
        a line saying over how many cars the bootstrap ran; ``""`` before :meth:`add_intervals`."""
        rows = {
            f"{TASK_LABELS[task]}, {m}": self.intervals[task][m]
            for task in ("absolute", "relative")
            if task in self.intervals
            for m in estimates
        }
        if not rows:
            return ""
        info = self.protocol.get("intervals", {})
        n = info.get("cars", 0)
        return (
            format_intervals(rows, label="headline (estimate)")
            + f"\n95% bootstrap over {n} car{'s' if n != 1 else ''} ({info.get('unit', 'cars')}); "
            "percentages, median in degrees"
        )

    def table(self) -> str:
        """The headline figures with their intervals (:meth:`headline_table`, when computed), then
        every report as a text table (:func:`format_reports`), absolute pose first."""
        ordered = {k: self.reports[k] for k in ("absolute", "relative") if k in self.reports}
        full = (
            format_reports(ordered)
            + "\n"
            + "; ".join(f"{k}: {TASK_LABELS[k].split(' ', 1)[1].strip('()')}" for k in ordered)
        )
        head = self.headline_table()
        conf = self.confidence_table()
        full = f"{full}\n\n{conf}" if conf else full
        return f"{head}\n\n{full}" if head else full

    def confidence_table(self, estimate: str = "fourier") -> str:
        """The risk-coverage rows of :meth:`add_confidence` (:func:`format_risk_coverage`); ``""`` before."""
        return format_risk_coverage(self.confidence, estimate) if self.confidence.get("risk_coverage") else ""

    def per_mesh(self, estimate: str = "fourier") -> Dict[str, Dict[str, Dict[str, float]]]:
        """Reports of one estimator for each mesh: ``{mesh: {"relative": report, "absolute": report}}``.

        Which object a model fails on says more than the aggregate (a shape unlike any training
        car, a symmetric body); the counts add up to the aggregate's.
        """
        if estimate not in METHODS:
            raise ValueError(f"estimate must be one of {list(METHODS)}, got {estimate!r}")
        out: Dict[str, Dict[str, Dict[str, float]]] = {}
        for m, name in enumerate(self.protocol["meshes"]):
            if name in out:  # two meshes of one name (in-memory meshes): keep both
                name = f"{name} #{m}"
            out[name] = {}
            for task, data in (("relative", self.relative), ("absolute", self.absolute)):
                if "mesh" not in data:
                    continue
                sel = data["mesh"] == m
                if np.any(sel):
                    out[name][task] = pose_report(data[estimate][sel], data["true"][sel])
        return out

    def per_mesh_table(self, estimate: str = "fourier", task: str = "relative") -> str:
        """:meth:`per_mesh` of one task as a text table, one row per mesh (by file name)."""
        per = {name: r[task] for name, r in self.per_mesh(estimate).items() if task in r}
        labels = short_labels(list(per))
        rows = {labels[name]: report for name, report in per.items()}
        if not rows:
            raise ValueError(f"no {task} reports per mesh")
        return format_reports(rows, label=f"{task} ({estimate}), mesh")

    def to_json(self) -> Dict[str, Any]:
        """Protocol, reports, per-mesh reports (Fourier estimate) and the intervals (when computed:
        ``{task: {estimate: {key: Interval.as_dict()}}}``) as plain JSON-able values (no
        per-sample arrays)."""
        doc = {"protocol": self.protocol, "reports": self.reports, "per_mesh": self.per_mesh()}
        if self.confidence:
            doc["confidence"] = self.confidence
        if self.intervals:
            doc["intervals"] = {
                task: {m: {k: iv.as_dict() for k, iv in per.items()} for m, per in by.items()}
                for task, by in self.intervals.items()
            }
        return doc


def _reliability(conf, err: np.ndarray) -> Dict[str, Any]:
    """Predicted against observed for calibrated confidences ``conf`` of estimates with errors ``err``."""
    ok, flip = err <= ACCURATE_DEG, err > FLIP_DEG
    flagged = np.asarray(conf.likely_flip, bool)
    return {
        "mean_confidence": float(np.mean(conf.confidence)),
        "observed_accurate": float(np.mean(ok)),
        "mean_p_flip": float(np.mean(conf.p_flip)),
        "observed_flip": float(np.mean(flip)),
        "likely_flips": int(flagged.sum()),
        "flips_among_likely": float(np.mean(flip[flagged])) if flagged.any() else None,
        "accurate": reliability(conf.confidence, ok),
        "flip": reliability(conf.p_flip, flip),
    }


def format_risk_coverage(summary: Mapping[str, Any], estimate: str = "fourier") -> str:
    """A text table of :meth:`MeshEvaluation.add_confidence`'s risk-coverage rows of one estimate,
    with a line saying whether (and on what) the confidence is calibrated."""
    rc = summary.get("risk_coverage") or {}
    if not rc:
        raise ValueError("no risk-coverage rows to format")
    calibrated = summary.get("calibrated")
    head = f"{'risk-coverage (' + estimate + ')':<26} {'coverage':>8} {'n':>7} {'acc-36':>7} {'<=5°':>7} {'flips':>7}"
    head += f" {'min conf':>8}" if calibrated else ""
    lines = [head, "-" * len(head)]
    for task, by in rc.items():
        for row in by[estimate]:
            cells = f"{TASKS_SHORT.get(task, task):<26} {100 * row['coverage']:>7.0f}% {row['n']:>7d}"
            cells += "".join(f" {100 * row[k]:>6.1f}%" for k in ("accuracy_36", "within_5", "opposite"))
            if calibrated and "min_confidence" in row:
                cells += f" {100 * row['min_confidence']:>7.1f}%"
            lines.append(cells)
    if calibrated:
        cal = summary.get("calibration", {})
        split = cal.get("split") or {}
        lines.append(
            f"the most confident first; confidence = P(error <= {ACCURATE_DEG:g}°) calibrated on the val families of "
            f"{split.get('name', '?')} ({cal.get('date', 'undated')}, backgrounds {cal.get('backgrounds', '?')})"
        )
        for task, r in summary.get("reliability", {}).items():
            lines.append(
                f"{task}: mean confidence {100 * r['mean_confidence']:.1f}% (observed within {ACCURATE_DEG:g}°: "
                f"{100 * r['observed_accurate']:.1f}%), mean P(flip) {100 * r['mean_p_flip']:.1f}% (observed "
                f"{100 * r['observed_flip']:.1f}%), {r['likely_flips']} flagged as likely flips"
            )
    else:
        lines.append(
            "the most confident first, ranked by the UNCALIBRATED score log(A/K): the model carries no "
            "calibration (`orbitnet calibrate`), so no confidence is printed"
        )
    return "\n".join(lines)


#: Short task names of the risk-coverage table.
TASKS_SHORT = {"absolute": "absolute (vs reference)", "relative": "relative (pairs)"}


def short_labels(names: Sequence[str]) -> Dict[str, str]:
    """The shortest unique trailing path of each name, without the file suffix
    (``155-DTM`` for ``.../155-DTM/155-DTM.acc``; ``<id>/models/model_normalized`` in a
    ShapeNetCore tree, whose files all share one name)."""
    parts = {n: (Path(n).with_suffix("").parts if Path(n).suffix else (n,)) for n in names}
    labels: Dict[str, str] = {}
    for n, p in parts.items():
        for k in range(1, len(p) + 1):
            tail = p[-k:]
            if sum(1 for q in parts.values() if q[-k:] == tail) == 1:
                break
        label = "/".join(tail)
        labels[n] = label if label not in labels.values() else f"{label} #{len(labels)}"
    return labels
