"""The health monitor's flags in a run folder: a method's diagnostics arrays, ``summary.json``'s ``health``.

The agents' monitor (:mod:`fearfield_skrl.shield.health`) flags a trial once, at a step, naming the signals
that tripped. :func:`health_arrays` keeps the flagged trials of a method's run in its diagnostics arrays
(``health_trial``, ``health_signals``, ``health_first_step``, and per shift ``shift{i}_health_flags``: each
flag's step relative to its trial's first step of the shift, what ``shift_timeline.png``'s health strip
marks); :func:`health_summary` gives, per shielded method, the trials flagged, the first step flagged and
how many trials each signal flagged.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from fearfield_skrl.shield.health import SIGNALS, HealthState, signal_names


def flagged_trials(trials: np.ndarray, health: HealthState) -> dict[str, np.ndarray]:
    """The flagged trials of one agent (``trials`` its envs' trial numbers): trial, signal bits, step."""
    flagged = health.signals != 0
    return {
        "health_trial": trials[flagged].astype(np.int64),
        "health_signals": health.signals[flagged].astype(np.int64),
        "health_first_step": health.first_step[flagged].astype(np.int64),
    }


def health_arrays(
    parts: Sequence[Mapping[str, np.ndarray]], trace: Mapping[str, np.ndarray], shifts: Sequence[tuple[int, int]]
) -> dict[str, np.ndarray]:
    """The flags of every part of a method's run (each :func:`flagged_trials`), joined in trial order, and each
    shift's flags relative to the trial's first step of the shift's episode (from the step ``trace``; a trial
    that never reached the shift has no relative flag there)."""
    joined = {name: np.concatenate([part[name] for part in parts]) for name in parts[0]}
    order = np.argsort(joined["health_trial"], kind="stable")
    arrays = {name: values[order] for name, values in joined.items()}
    for index, episode in shifts:
        relative = []
        for trial, step in zip(arrays["health_trial"], arrays["health_first_step"], strict=True):
            rows = (trace["trial"] == trial) & (trace["episode"] == episode)
            if rows.any():
                relative.append(int(step) - int(trace["t"][np.flatnonzero(rows)[0]]))
        arrays[f"shift{index}_health_flags"] = np.asarray(relative, dtype=np.int64)
    return arrays


def health_summary(arrays_by_method: Mapping[str, Mapping[str, np.ndarray]]) -> dict[str, Any]:
    """Per method with a monitor (its arrays carry ``health_trial``): ``trials_flagged``, the ``trials``, the
    ``first_step`` flagged (the earliest over trials, ``None`` without a flag) and, per signal, the trials it
    flagged (a trial may trip several)."""
    summary = {}
    for method, arrays in arrays_by_method.items():
        if "health_trial" not in arrays:
            continue
        bits = arrays["health_signals"]
        summary[method] = {
            "trials_flagged": int(arrays["health_trial"].size),
            "trials": arrays["health_trial"].tolist(),
            "first_step": int(arrays["health_first_step"].min()) if bits.size else None,
            "signals": {name: sum(name in signal_names(int(b)) for b in bits) for name in SIGNALS},
        }
    return summary
