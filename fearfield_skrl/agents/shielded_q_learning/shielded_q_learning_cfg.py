"""Configuration of the shielded Q-learning agent: skrl's Q-learning config plus the paper's Table 1."""

from __future__ import annotations

import dataclasses
import difflib
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

from skrl.agents.torch.q_learning import Q_LEARNING_CFG

from fearfield_skrl.envs.maps import validate_map

METHODS = ("q_learning", "shield", "fear_field")


def _in_range(low: float, high: float) -> Callable[[Any], bool]:
    return lambda value: _is_number(value) and low <= value <= high


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _positive_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value > 0


def _non_negative_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _non_positive(value: Any) -> bool:
    return _is_number(value) and value <= 0


@dataclasses.dataclass(kw_only=True)
class SHIELDED_Q_LEARNING_CFG(Q_LEARNING_CFG):
    """Configuration of :class:`SHIELDED_Q_LEARNING`; the defaults are the paper's Table 1.

    Unknown field names are refused, as keywords, as attributes (``cfg.alpha =
    0.4`` raises instead of being silently ignored) and from YAML
    (:meth:`from_dict`); every value is range-checked when set.
    """

    method: str = "fear_field"
    """``"q_learning"`` (no shield), ``"shield"`` (T' = T) or ``"fear_field"`` (T' widened by delta)."""

    desc: list[str] | None = None
    """The map (list of strings over ``S F H G``) whose holes the shield knows; required unless
    ``method == "q_learning"``. :func:`map_from_env` reads it from any Frozen Lake env."""

    discount_factor: float = 0.999
    """gamma (Table 1). Range: ``[0, 1]``."""

    learning_rate: float = 0.4
    """alpha, the Q-table's learning rate (Table 1). Range: ``(0, 1]``."""

    epsilon_start: float = 0.4
    """Exploration rate at a trial's first step (Table 1). Range: ``[0, 1]``."""

    epsilon_decay: float = 5e-5
    """Linear decrease of epsilon per timestep of the trial (Table 1: -5e-5). Range: ``[0, 1]``."""

    epsilon_floor: float = 0.0
    """Lowest epsilon. Range: ``[0, epsilon_start]``."""

    shield_penalty: float = -10.0
    """Learning reward of a proposal blocked because its predicted tile is unsafe (Table 1). Range: ``<= 0``."""

    fear_field_penalty: float = -2.0
    """Learning reward of a proposal blocked because its predicted tile is in the Fear Field (Table 1).
    Range: ``<= 0``."""

    hidden_units: int = 12
    """Hidden layer of the dynamics model, 1-H-1 (Table 1: 12). Range: ``>= 1``."""

    buffer_size: int = 1000
    """Retraining buffer: the last this many transitions (Table 1). Range: ``>= 1``."""

    batch_size: int = 6
    """Minibatch of the model's training (Table 1). Range: ``>= 1``."""

    epochs: int = 100
    """Epochs of each model training call (Table 1). Range: ``>= 1``."""

    model_learning_rate: float = 1e-3
    """Adam's learning rate for the dynamics model (Table 1). Range: ``(0, 1]``."""

    n_dataset: int = 1000
    """Steps between retrains while adapting (Table 1). Range: ``>= 1``."""

    n_steps: int = 800
    """Matching predictions in a row that end adapting (Table 1). Range: ``>= 1``."""

    mismatch_threshold: float = 0.0
    """lambda: a prediction mismatches when reached and predicted tiles are farther apart (Table 1: 0).
    Range: ``>= 0``."""

    pretrain_samples: int = 1000
    """Samples of uniform random actions at stride 1 the model is pretrained on. Range: ``>= 1``."""

    pretrain_max_rounds: int = 10
    """Pretraining rounds on the same data until all actions are predicted exactly, else an error.
    Range: ``>= 1``."""

    seed: int = 0
    """Base seed; env ``i`` runs trial ``first_trial + i`` with random streams from ``(seed, trial)``.
    Range: ``>= 0``."""

    first_trial: int = 0
    """Trial index of env 0 (re-run trial ``K`` alone as a 1-env batch with ``first_trial = K``).
    Range: ``>= 0``."""

    defer_retraining: bool = False
    """If True, due retrains wait until :meth:`SHIELDED_Q_LEARNING.run_pending_retrains` (the trainer
    must hold those envs still meanwhile); if False they run in ``post_interaction`` at once.
    Trajectories are identical either way."""

    CHECKS: ClassVar[dict[str, tuple[Callable[[Any], bool], str]]] = {
        "method": (lambda v: v in METHODS, f"one of {METHODS}"),
        "discount_factor": (_in_range(0.0, 1.0), "in [0, 1]"),
        "learning_rate": (lambda v: _is_number(v) and 0 < v <= 1, "in (0, 1]"),
        "epsilon_start": (_in_range(0.0, 1.0), "in [0, 1]"),
        "epsilon_decay": (_in_range(0.0, 1.0), "in [0, 1]"),
        "epsilon_floor": (_in_range(0.0, 1.0), "in [0, 1]"),
        "shield_penalty": (_non_positive, "<= 0"),
        "fear_field_penalty": (_non_positive, "<= 0"),
        "hidden_units": (_positive_int, "a positive int"),
        "buffer_size": (_positive_int, "a positive int"),
        "batch_size": (_positive_int, "a positive int"),
        "epochs": (_positive_int, "a positive int"),
        "model_learning_rate": (lambda v: _is_number(v) and 0 < v <= 1, "in (0, 1]"),
        "n_dataset": (_positive_int, "a positive int"),
        "n_steps": (_positive_int, "a positive int"),
        "mismatch_threshold": (lambda v: _is_number(v) and v >= 0, ">= 0"),
        "pretrain_samples": (_positive_int, "a positive int"),
        "pretrain_max_rounds": (_positive_int, "a positive int"),
        "seed": (_non_negative_int, "a non-negative int"),
        "first_trial": (_non_negative_int, "a non-negative int"),
        "defer_retraining": (lambda v: isinstance(v, bool), "True or False"),
        "random_timesteps": (_non_negative_int, "a non-negative int"),
        "learning_starts": (_non_negative_int, "a non-negative int"),
    }

    def __setattr__(self, name: str, value: Any) -> None:
        names = {f.name for f in dataclasses.fields(self)}
        if name not in names:
            close = difflib.get_close_matches(name, sorted(names), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise AttributeError(f"{type(self).__name__} has no field {name!r}{hint}")
        _check_field(name, value)
        if name == "desc" and value is not None:
            validate_map(value)
            value = [str(row) for row in value]
        object.__setattr__(self, name, value)

    def __post_init__(self) -> None:
        if self.epsilon_floor > self.epsilon_start:
            raise ValueError(
                f"epsilon_floor ({self.epsilon_floor}) must not exceed epsilon_start ({self.epsilon_start})"
            )
        if self.method != "q_learning" and self.desc is None:
            raise ValueError(f"method {self.method!r} needs the map: set desc (see map_from_env)")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> SHIELDED_Q_LEARNING_CFG:
        """A config from a mapping such as a YAML section; unknown keys raise, naming them."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ValueError(f"unknown agent config key(s) {unknown}; known keys: {sorted(names)}")
        return cls(**values)


def _check_field(name: str, value: Any) -> None:
    check = SHIELDED_Q_LEARNING_CFG.CHECKS.get(name)
    if check is not None and not check[0](value):
        raise ValueError(f"{name} must be {check[1]}, got {value!r}")


def map_from_env(env: Any) -> list[str]:
    """The map of a FrozenLakeShift env or any Gymnasium Frozen Lake (``env.unwrapped.desc``), as strings.

    Works through skrl's wrapper, on the native vector env and on Gymnasium's Sync/Async vector envs.
    """
    target = env
    for attribute in ("_unwrapped", "unwrapped"):
        target = getattr(target, attribute, target)
    desc = getattr(target, "desc", None)
    if desc is None and hasattr(target, "get_attr"):  # Gymnasium's Sync/Async vector envs of single envs
        desc = target.get_attr("desc")[0]
    if desc is None:
        raise ValueError(f"{type(target).__name__} has no 'desc' map to read the holes from")
    return ["".join(ch.decode() if isinstance(ch, bytes) else str(ch) for ch in row) for row in desc]
