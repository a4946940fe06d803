"""An error, not a silent no-op, when a config field the agent has already read is changed.

The agent reads some fields once (when it is made, or when it creates its per-env state at the first
``act``) and every other field at each use, so a change to those takes effect at once; :class:`UsedFields`
remembers the values of the first kind and names the field that changed since.
"""

from __future__ import annotations

from typing import Any

USED_WHEN_MADE = ("method", "desc", "seed", "unsafe_tiles")
"""cfg fields the agent reads when it is made."""
USED_WHEN_PREPARED = (
    "autoreset_mode",
    "first_trial",
    "buffer_size",
    "n_dataset",
    "n_steps",
    "mismatch_threshold",
    "mismatch_window",
    "mismatch_rate",
    "fear_field_width",
    "width_quantile",
    "static_width",
    "conformal_miscoverage",
    "conformal_step",
    "fallback_distance",
    "release_evidence",
    "release_requires_retrain",
    "release_on_retrain",
    "hidden_units",
    "model",
    "model_max_stride",
    "move_set",
    "displacement_radius",
    "count_prior",
    "detector",
    "false_alarm_rate",
    "risk",
    "horizon",
    "hazard_memory",
    "hazard_prior_strength",
    "hazard_confidence",
    "hazard_forgets",
    "health_window",
    "pretrain_samples",
    "pretrain_max_rounds",
    "pretrain_max_starts",
)
"""cfg fields the agent reads when it creates its per-env state (at the first ``act``)."""


class UsedFields:
    """The values of the cfg fields ``names`` as they were when read."""

    def __init__(self, cfg: Any, names: tuple[str, ...]) -> None:
        self.names = names
        self.values = tuple(cfg.__dict__[name] for name in names)

    def check(self, cfg: Any) -> None:
        """Raise, naming the field, if one was changed since (one tuple comparison; the loop runs only to
        name the field)."""
        values = cfg.__dict__
        if tuple(values[name] for name in self.names) == self.values:
            return
        for name, used in zip(self.names, self.values, strict=True):
            now = values[name]
            if now != used:
                raise RuntimeError(
                    f"cfg.{name} changed from {used!r} to {now!r} after the agent read it; the agent would "
                    f"ignore the change: make a new agent with the new config"
                )
