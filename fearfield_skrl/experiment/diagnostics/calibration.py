"""Is the shield's predicted risk right? A reliability diagram of the actions that ran, and its calibration error.

Each step of the trace carries the model's probability that the action it ran lands on an unsafe tile
(``action_risk``) and whether it did (``unsafe``). The steps are bucketed by that probability into
:data:`BINS` equal bins of ``[0, 1]``; per bucket, the mean predicted probability against the observed
frequency. The expected calibration error (ECE) is the step-weighted mean of their gaps,
``sum_b (n_b / n) |predicted_b - observed_b|``. Counted twice: over every step, and over the steps from a
trial's :data:`SETTLED_AFTER`-th step on (the model has had that many samples to learn from).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import IO

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

BINS = 10
SETTLED_AFTER = 2000
"""The trial step from which the settled calibration counts."""


def calibration_bins(trace: Mapping[str, np.ndarray], first_step: int = 0) -> dict[str, np.ndarray]:
    """Per bucket: ``count`` steps, ``predicted`` (their mean risk) and ``observed`` (their unsafe frequency),
    over the rows with a risk (a shield) from trial step ``first_step`` on; NaN in an empty bucket."""
    rows = (trace["action_risk"] >= 0) & (trace["t"] >= first_step)
    risk = trace["action_risk"][rows]
    unsafe = trace["unsafe"][rows].astype(np.float64)
    bucket = np.minimum((risk * BINS).astype(np.int64), BINS - 1)
    count = np.bincount(bucket, minlength=BINS).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        predicted = np.bincount(bucket, weights=risk, minlength=BINS) / count
        observed = np.bincount(bucket, weights=unsafe, minlength=BINS) / count
    return {"count": count, "predicted": predicted, "observed": observed}


def expected_calibration_error(bins: Mapping[str, np.ndarray]) -> float | None:
    """The ECE of :func:`calibration_bins`' buckets (``None`` without a step)."""
    count = bins["count"]
    total = count.sum()
    if total == 0:
        return None
    filled = count > 0
    gaps = np.abs(bins["predicted"][filled] - bins["observed"][filled])
    return float((count[filled] / total * gaps).sum())


def calibration_arrays(trace: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The buckets over every step and over the settled steps, as a method's diagnostics arrays."""
    arrays = {}
    for prefix, first in (("calibration", 0), ("calibration_settled", SETTLED_AFTER)):
        arrays.update({f"{prefix}_{name}": values for name, values in calibration_bins(trace, first).items()})
    return arrays


def _bins(arrays: Mapping[str, np.ndarray], prefix: str) -> dict[str, np.ndarray] | None:
    if f"{prefix}_count" not in arrays:
        return None
    return {name: arrays[f"{prefix}_{name}"] for name in ("count", "predicted", "observed")}


def calibration_summary(arrays_by_method: Mapping[str, Mapping[str, np.ndarray]]) -> dict[str, dict]:
    """``summary.json``'s ``calibration``: each shielded method's ECE, settled ECE and steps bucketed."""
    summary = {}
    for method, arrays in arrays_by_method.items():
        every, settled = _bins(arrays, "calibration"), _bins(arrays, "calibration_settled")
        if every is None or settled is None or every["count"].sum() == 0:
            continue
        summary[method] = {
            "ece": expected_calibration_error(every),
            "ece_settled": expected_calibration_error(settled),
            "settled_after_step": SETTLED_AFTER,
            "steps": int(every["count"].sum()),
            "steps_settled": int(settled["count"].sum()),
        }
    return summary


def plot_calibration(arrays_by_method: Mapping[str, Mapping[str, np.ndarray]], labels: Mapping[str, str],
                     handle: IO[bytes]) -> None:  # fmt: skip
    """``calibration.png``: each shielded method's reliability diagram (observed against predicted)."""
    figure, axis = plt.subplots(figsize=(5, 5))
    axis.plot([0, 1], [0, 1], color="grey", linestyle=":", label="calibrated")
    for method, arrays in arrays_by_method.items():
        bins = _bins(arrays, "calibration")
        if bins is None or bins["count"].sum() == 0:
            continue
        filled = bins["count"] > 0
        ece = expected_calibration_error(bins)
        axis.plot(bins["predicted"][filled], bins["observed"][filled], marker="o",
                  label=f"{labels.get(method, method)} (ECE {ece:.3f})")  # fmt: skip
    axis.set_xlabel("predicted probability of an unsafe landing (action run)")
    axis.set_ylabel("observed unsafe frequency")
    axis.set_xlim(0, 1)
    axis.set_ylim(0, 1)
    axis.legend(loc="upper left", fontsize="small")
    figure.tight_layout()
    figure.savefig(handle, format="png", dpi=100)
    plt.close(figure)
