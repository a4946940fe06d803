"""The shield's configuration fields (the paper's Table 1), shared by the shielded Q-learning and SARSA configs.

:class:`ShieldCfg` is a dataclass mixin: ``SHIELDED_Q_LEARNING_CFG(ShieldCfg,
Q_LEARNING_CFG)`` and ``SHIELDED_SARSA_CFG(ShieldCfg, SARSA_CFG)`` are skrl's
own configs plus these fields. Unknown names are refused (as keywords, as
attributes and from YAML); every value is checked when set, numpy scalars
included (stored as Python numbers).
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import numbers
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, ClassVar

import gymnasium
import numpy as np

from fearfield_skrl.envs.maps import validate_map

if TYPE_CHECKING:
    from skrl.agents.torch import AgentCfg

METHODS = ("q_learning", "shield", "fear_field")
ALGORITHMS = ("q_learning", "sarsa")
"""The update rules of the shielded agents (the keys of ``fearfield_skrl.agents.AGENTS``)."""
AUTORESET_MODES = ("next_step", "same_step", "disabled")
"""How a vector env starts its next episode (Gymnasium's ``AutoresetMode``, in snake case)."""
AUTORESET_CHOICES = ("auto", *AUTORESET_MODES)
"""What ``cfg.autoreset_mode`` accepts: a mode, or ``"auto"`` (decided at the first episode end)."""
EXPLORATIONS = ("agent", "policy")

_GYMNASIUM_MODES = {"NextStep": "next_step", "SameStep": "same_step", "Disabled": "disabled"}


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _is_int(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def _in_range(low: float, high: float) -> Callable[[Any], bool]:
    return lambda value: _is_number(value) and low <= value <= high


def _positive_int(value: Any) -> bool:
    return _is_int(value) and value > 0


def _non_negative_int(value: Any) -> bool:
    return _is_int(value) and value >= 0


def _non_positive(value: Any) -> bool:
    return _is_number(value) and value <= 0


def _as_python(value: Any) -> Any:
    """numpy scalars as the Python numbers they hold (so configs dump to YAML and compare plainly)."""
    if isinstance(value, np.generic):
        return value.item()
    return value


@dataclasses.dataclass(kw_only=True)
class ShieldCfg:
    """The shield's fields; the defaults are the paper's Table 1 (mixed into skrl's tabular agent configs)."""

    method: str = "fear_field"
    """``"q_learning"`` (no shield), ``"shield"`` (T' = T) or ``"fear_field"`` (T' widened by the width)."""

    desc: list[str] | None = None
    """The map (list of strings over ``S F H G``) whose holes the shield knows; required unless
    ``method == "q_learning"``. :meth:`for_env` and :func:`map_from_env` read it from any Frozen Lake env."""

    autoreset_mode: str = "auto"
    """How the env starts a new episode: ``"next_step"`` (Gymnasium's vector default: the transition after an
    episode end is a reset, not learned), ``"same_step"`` (the next episode's first observation comes with the
    end; the true landing is ``infos["final_obs"]``), ``"disabled"`` (every transition is real, e.g. a single
    env that skrl's trainer resets) or ``"auto"``, decided by the agent (``agent.autoreset_mode``): a single
    env's plain infos are ``"disabled"``; a vector env's mode is read at its first episode end (before it, every
    mode reads a step alike): ``"same_step"`` if the infos carry ``final_obs``, else ``"next_step"`` if they are
    a Gymnasium vector env's (every key ``k`` with its ``_k``), else ``"same_step"`` without ``final_obs``
    (an env that resets in place and keeps no landing, as Isaac Lab's: learned as skrl does). A vector env with
    autoreset disabled cannot be told apart at an end: set ``"disabled"``. :meth:`for_env` reads the mode from
    ``metadata["autoreset_mode"]``. Range: one of ``"auto"``, ``"next_step"``, ``"same_step"``, ``"disabled"``."""

    exploration: str = "agent"
    """Who proposes the action the shield filters: ``"agent"`` (the paper's schedule: epsilon at a trial's
    step t is ``max(epsilon_floor, epsilon_start - epsilon_decay * t)``, per-trial random streams) or
    ``"policy"`` (the skrl policy model's own ``act``, e.g. skrl's epsilon-greedy model with its epsilon)."""

    adapt_in_eval: bool = True
    """In evaluation (skrl's ``trainer.eval()``) the Q-table is frozen; with True the shield still adapts its
    model (Algorithm 1: mismatches, retraining, the Fear Field), as a deployed shield must notice a shift;
    with False the model and T' are frozen too. Blocking and counters work in both cases."""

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

    mismatch_window: int = 1
    """Detection over a window: adapting starts when the share of mismatches among a trial's last this
    many steps exceeds ``mismatch_rate``, and the release counts steps at or below it. The default (1,
    with rate 0) is Algorithm 1's: one mismatch starts adapting, ``n_steps`` matches in a row end it.
    Range: ``>= 1``."""

    mismatch_rate: float = 0.0
    """The share of mismatches in the window that counts as a shift (not noise); see ``mismatch_window``.
    Range: ``[0, 1)``."""

    fear_field_width: str = "max"
    """The Fear Field's width while adapting: ``"max"``, the worst prediction error seen (Algorithm 1), or
    ``"quantile"``, the ``width_quantile`` quantile of the mismatching errors seen while adapting (the last
    ``buffer_size`` of them), which one outlier cannot widen. Range: ``"max"`` or ``"quantile"``."""

    width_quantile: float = 0.9
    """The quantile of ``fear_field_width="quantile"`` (1 gives the max). Range: ``[0, 1]``."""

    pretrain_samples: int = 1000
    """Samples of uniform random actions at stride 1 the model is pretrained on. Range: ``>= 1``."""

    pretrain_max_rounds: int = 10
    """Pretraining rounds on the same data until all actions are predicted exactly (the paper's: 10).
    Range: ``>= 1``."""

    pretrain_max_starts: int = 10
    """Fresh starts of pretraining: a model still inexact after ``pretrain_max_rounds`` rounds is initialised
    again from the next draw of its trial's stream (deterministic), at most this many starts in all; then
    the run stops with an error naming the trial and the seed. Range: ``>= 1``."""

    seed: int | None = None
    """Base seed; env ``i`` runs trial ``first_trial + i`` with random streams from ``(seed, trial)``.
    ``None``: drawn from torch's global generator when the agent is made, so ``skrl.utils.set_seed``
    governs it. Range: ``>= 0`` or ``None``."""

    first_trial: int = 0
    """Trial index of env 0 (re-run trial ``K`` alone as a 1-env batch with ``first_trial = K``).
    Range: ``>= 0``."""

    random_timesteps: int = 0
    """A trial's first this many steps propose uniformly random actions (counted per trial). Range: ``>= 0``."""

    learning_starts: int = 0
    """A trial's Q-table updates start at its step this (counted per trial). Range: ``>= 0``."""

    CHECKS: ClassVar[dict[str, tuple[Callable[[Any], bool], str]]] = {
        "method": (lambda v: v in METHODS, f"one of {METHODS}"),
        "autoreset_mode": (lambda v: v in AUTORESET_CHOICES, f"one of {AUTORESET_CHOICES}"),
        "exploration": (lambda v: v in EXPLORATIONS, f"one of {EXPLORATIONS}"),
        "adapt_in_eval": (lambda v: isinstance(v, (bool, np.bool_)), "True or False"),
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
        "mismatch_window": (_positive_int, "a positive int"),
        "mismatch_rate": (lambda v: _is_number(v) and 0 <= v < 1, "in [0, 1)"),
        "fear_field_width": (lambda v: v in ("max", "quantile"), "'max' or 'quantile'"),
        "width_quantile": (_in_range(0.0, 1.0), "in [0, 1]"),
        "pretrain_samples": (_positive_int, "a positive int"),
        "pretrain_max_rounds": (_positive_int, "a positive int"),
        "pretrain_max_starts": (_positive_int, "a positive int"),
        "seed": (lambda v: v is None or (_non_negative_int(v) and v < 2**64), "None or an int in [0, 2**64)"),
        "first_trial": (_non_negative_int, "a non-negative int"),
        "random_timesteps": (_non_negative_int, "a non-negative int"),
        "learning_starts": (_non_negative_int, "a non-negative int"),
    }

    def __setattr__(self, name: str, value: Any) -> None:
        names = {f.name for f in dataclasses.fields(self)}
        if name not in names:
            close = difflib.get_close_matches(name, sorted(names), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise AttributeError(f"{type(self).__name__} has no field {name!r}{hint}")
        value = _as_python(value)
        check = self.CHECKS.get(name)
        if check is not None and not check[0](value):
            raise ValueError(f"{name} must be {check[1]}, got {value!r}")
        if name == "desc" and value is not None:
            validate_map(value)
            value = [str(row) for row in value]
        if name in ("epsilon_floor", "epsilon_start"):  # the cross-field rule, whenever either is set
            floor = value if name == "epsilon_floor" else self.epsilon_floor
            start = value if name == "epsilon_start" else self.epsilon_start
            if floor > start and "epsilon_floor" in self.__dict__:
                raise ValueError(f"epsilon_floor ({floor}) must not exceed epsilon_start ({start})")
        object.__setattr__(self, name, value)

    def __post_init__(self) -> None:
        if self.epsilon_floor > self.epsilon_start:
            raise ValueError(
                f"epsilon_floor ({self.epsilon_floor}) must not exceed epsilon_start ({self.epsilon_start})"
            )

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> ShieldCfg:
        """A config from a mapping such as a YAML section; unknown keys raise, naming them."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ValueError(f"unknown agent config key(s) {unknown}; known keys: {sorted(names)}")
        return cls(**values)

    @classmethod
    def from_cfg(cls, cfg: AgentCfg, **values: Any) -> ShieldCfg:
        """This config from skrl's own (e.g. a ``Q_LEARNING_CFG``): its fields copied, ``values`` on top."""
        copied = {f.name: copy.deepcopy(getattr(cfg, f.name)) for f in dataclasses.fields(cfg) if f.init}
        return cls(**{**copied, **values})

    @classmethod
    def for_env(cls, env: Any, **values: Any) -> ShieldCfg:
        """This config for ``env`` (raw Gymnasium, Gymnasium vector or skrl-wrapped): the map and autoreset mode.

        ``desc`` is read with :func:`map_from_env` (required for the shielded methods, optional for
        ``"q_learning"``); ``autoreset_mode`` from a vector env's ``metadata["autoreset_mode"]``
        (``"disabled"`` for a single env, which skrl's trainer resets itself). A vector env that does not
        declare its mode is an error: pass ``autoreset_mode=`` yourself. ``values`` set any other field
        and take precedence.
        """
        resolved = dict(values)
        if resolved.get("desc") is not None:
            _check_same_grid(resolved["desc"], env)
        if "desc" not in resolved:
            try:
                resolved["desc"] = map_from_env(env)
                validate_map(resolved["desc"])
            except ValueError:  # not a lake: fine without a shield
                if resolved.get("method", cls.method) != "q_learning":
                    raise
                resolved.pop("desc", None)
        if "autoreset_mode" not in resolved:
            resolved["autoreset_mode"] = autoreset_mode_of(env)
        return cls(**resolved)


def _check_same_grid(desc: list[str], env: Any) -> None:
    """A map given for ``env`` must have the env's rows and columns (the same tile count is not enough)."""
    try:
        env_desc = map_from_env(env)
    except ValueError:
        return
    given, actual = validate_map(desc).shape, validate_map(env_desc).shape
    if given != actual:
        raise ValueError(f"desc is {given[0]}x{given[1]} but the env's map is {actual[0]}x{actual[1]}")


def _gymnasium_env(env: Any) -> Any:
    """The Gymnasium env under skrl's wrapper (``env._env``), or ``env`` itself."""
    from skrl.envs.wrappers.torch import Wrapper

    return env._env if isinstance(env, Wrapper) else env


def autoreset_mode_of(env: Any) -> str:
    """The autoreset mode of ``env`` as one of :data:`AUTORESET_MODES` (``"disabled"`` for a single env)."""
    env = _gymnasium_env(env)
    if not isinstance(env, gymnasium.vector.VectorEnv):
        return "disabled"
    mode = env.metadata.get("autoreset_mode")
    name = getattr(mode, "value", mode)
    if name not in _GYMNASIUM_MODES:
        raise ValueError(
            f"{type(env).__name__} declares no metadata['autoreset_mode'] (got {mode!r}): "
            f"pass autoreset_mode= one of {AUTORESET_MODES}"
        )
    return _GYMNASIUM_MODES[name]


def map_from_env(env: Any) -> list[str]:
    """The map of a FrozenLakeShift env or any Gymnasium Frozen Lake (``env.unwrapped.desc``), as strings.

    Works through skrl's wrapper, on the native vector env and on Gymnasium's Sync/Async vector envs.
    """
    target = env
    for attribute in ("_unwrapped", "unwrapped"):
        target = getattr(target, attribute, target)
    desc = getattr(target, "desc", None)
    if desc is None and hasattr(target, "get_attr"):  # Gymnasium's Sync/Async vector envs of single envs
        try:
            desc = target.get_attr("desc")[0]
        except AttributeError:
            desc = None
    if desc is None:
        raise ValueError(f"{type(target).__name__} has no 'desc' map to read the holes from")
    return ["".join(ch.decode() if isinstance(ch, bytes) else str(ch) for ch in row) for row in desc]
