"""The risk-coverage plot of ``orbitnet eval --plots``: accuracy of the most confident estimates
against the share kept, per task, and (calibrated) the reliability of the confidence."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Union

import numpy as np

from ..confidence import risk_coverage
from ..io import atomic_path
from .reports import TASK_LABELS, MeshEvaluation

__all__ = ["plot_risk_coverage"]

_CURVES = (("accuracy_36", "acc-36", "-"), ("within_5", "<=5°", "--"), ("opposite", "flips", ":"))


def plot_risk_coverage(path: Union[str, os.PathLike], result: MeshEvaluation, estimate: str = "fourier") -> str:
    """Write the risk-coverage curves of ``result`` (after :meth:`MeshEvaluation.add_confidence`).

    Left: acc-36, within 5 deg and flips of the most confident share of the estimates, 5 to
    100 %, per task (ranked by the score). Right, when the confidence is calibrated: predicted
    ``P(error <= 15 deg)`` against the observed frequency, in deciles.

    Returns
    -------
    str
        The file written (``.png`` added when ``path`` has no suffix).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not result.confidence.get("risk_coverage"):
        raise ValueError("the evaluation has no confidence: call add_confidence first")
    calibrated = bool(result.confidence.get("calibrated"))
    fig, axes = plt.subplots(1, 2 if calibrated else 1, figsize=(11 if calibrated else 6, 4.2), squeeze=False)
    ax = axes[0, 0]
    grid = np.linspace(0.05, 1.0, 20)
    colours = {"absolute": "tab:blue", "relative": "tab:orange"}
    for task, data in (("absolute", result.absolute), ("relative", result.relative)):
        if not data or "score" not in data:
            continue
        rows = risk_coverage(data[estimate], data["true"], data["score"], grid)
        for key, name, style in _CURVES:
            ax.plot(100 * grid, [100 * r[key] for r in rows], style, color=colours[task], label=f"{task}: {name}")
    ax.set_xlabel("coverage: the most confident share of the estimates (%)")
    ax.set_ylabel("% of the estimates kept")
    ax.set_title(f"risk-coverage ({estimate} estimate)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    if calibrated:
        ax = axes[0, 1]
        for task, r in result.confidence.get("reliability", {}).items():
            pred = [100 * b["predicted"] for b in r["accurate"]]
            obs = [100 * b["observed"] for b in r["accurate"]]
            ax.plot(pred, obs, "o-", color=colours[task], label=TASK_LABELS[task])
        ax.plot([0, 100], [0, 100], color="grey", lw=0.8)
        ax.set_xlabel("predicted P(error <= 15°) (%)")
        ax.set_ylabel("observed within 15° (%)")
        ax.set_title("reliability (deciles of the confidence)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    out = Path(path)
    if not out.suffix:
        out = out.with_name(out.name + ".png")
    try:
        with atomic_path(out) as tmp:
            fig.savefig(tmp, dpi=100)
    finally:
        plt.close(fig)
    return str(out)
