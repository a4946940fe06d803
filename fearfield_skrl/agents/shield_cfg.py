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
import functools
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from fearfield_skrl.agents.env_facts import (
    AUTORESET_MODES,
    autoreset_mode_of,
    check_same_grid,
    map_from_env,
    true_dynamics_of,
    unsafe_tiles_of,
)
from fearfield_skrl.envs.maps import UNSAFE_LETTERS, validate_map
from fearfield_skrl.envs.true_dynamics import TrueDynamics
from fearfield_skrl.shield.move_classes import MAX_RADIUS, MAX_STRIDE
from fearfield_skrl.validation import (
    BOOLEAN,
    NON_NEGATIVE,
    NON_NEGATIVE_INT,
    NON_POSITIVE,
    POSITIVE_INT,
    Rule,
    int_in,
    is_int,
    number_in,
    one_of,
)

if TYPE_CHECKING:
    from skrl.agents.torch import AgentCfg

METHODS = ("q_learning", "shield", "fear_field")
ALGORITHMS = ("q_learning", "sarsa")
"""The update rules of the shielded agents (the keys of ``fearfield_skrl.agents.AGENTS``)."""
AUTORESET_CHOICES = ("auto", *AUTORESET_MODES)
"""What ``cfg.autoreset_mode`` accepts: a mode, or ``"auto"`` (decided at the first episode end)."""
EXPLORATIONS = ("agent", "policy")
RELEASE_EVIDENCE = ("all", "informative")
"""What ``cfg.release_evidence`` accepts."""
MODELS = ("regression", "categorical", "counts", "oracle")
"""What ``cfg.model`` accepts: the paper's deterministic model, a probabilistic one, or the env's true dynamics."""
PROBABILISTIC_MODELS = ("categorical", "counts")
"""The models of :data:`MODELS` that predict a distribution over move classes."""
MAX_HORIZON = 8
"""The longest look-ahead ``cfg.horizon`` accepts (each step of it is a sweep over every (tile, action))."""
DETECTORS = ("auto", "mismatch", "likelihood")
"""What ``cfg.detector`` accepts."""
FEAR_FIELD_WIDTHS = ("max", "quantile", "static", "conformal")
"""What ``cfg.fear_field_width`` accepts."""
MOVE_SETS = ("axes", "displacements")
"""What ``cfg.move_set`` accepts."""
HAZARD_FORGETS = ("retrain", "changed", "alarm")
"""What ``cfg.hazard_forgets`` accepts."""
DISPLACEMENT_RADIUS = Rule(
    lambda v: v == "auto" or (is_int(v) and 1 <= v <= MAX_RADIUS), f"'auto' or an int in [1, {MAX_RADIUS}]"
)


UNSAFE_TILES = Rule(
    lambda v: isinstance(v, str) and len(v) > 0 and set(v) <= UNSAFE_LETTERS,
    "a non-empty string of map letters other than S F G W (capitals)",
)
ORACLE = Rule(
    lambda v: v is None or isinstance(v, TrueDynamics), "None, or an env's true dynamics (true_dynamics_of(env))"
)
SEED = Rule(lambda v: v is None or (is_int(v) and 0 <= v < 2**64), "None or an int in [0, 2**64)")


def setting(default: Any, rule: Rule) -> Any:
    """A config field with its default and the :class:`~fearfield_skrl.validation.Rule` every value set must pass."""
    return dataclasses.field(default=default, metadata={"rule": rule})


@functools.cache
def rules_of(cfg_class: type) -> dict[str, Rule]:
    """Each field's rule (the fields declared with :func:`setting`)."""
    return {f.name: f.metadata["rule"] for f in dataclasses.fields(cfg_class) if "rule" in f.metadata}


def _as_python(value: Any) -> Any:
    """numpy scalars as the Python numbers they hold (so configs dump to YAML and compare plainly)."""
    if isinstance(value, np.generic):
        return value.item()
    return value


@dataclasses.dataclass(kw_only=True)
class ShieldCfg:
    """The shield's fields; the defaults are the paper's Table 1 (mixed into skrl's tabular agent configs)."""

    method: str = setting("fear_field", one_of(*METHODS))
    """``"q_learning"`` (no shield), ``"shield"`` (T' = T) or ``"fear_field"`` (T' widened by the width)."""

    model: str = setting("regression", one_of(*MODELS))
    """The shield's dynamics model: ``"regression"``, the paper's (one predicted move per action, eq. 6);
    ``"categorical"``, an MLP from (tile features, action) to the probabilities of every move class (stay,
    or 1 .. ``model_max_stride`` tiles forward, sideways or back; every offset within ``displacement_radius``
    with ``move_set="displacements"``); ``"counts"``, a Dirichlet count per (tile, action) over the same classes
    (the tabular baseline); ``"oracle"``, no model: the env's true dynamics of the current episode (``oracle``,
    which :meth:`for_env` reads from the env), a baseline that bounds what any shield could do (with
    ``method="shield"``; it never adapts). A probabilistic model or the oracle blocks an action whose
    probability of an unsafe landing exceeds ``risk`` (docs/METHOD.md §6)."""

    risk: float = setting(0.05, number_in(0, 1, high_open=True))
    """delta of a probabilistic model: an action is unsafe where its predicted probability of an unsafe
    landing exceeds it; where every action does, the least risky runs (a fallback). The regression model's
    probabilities are 0 or 1, so any value gives the paper's rule."""

    horizon: int = setting(1, int_in(1, MAX_HORIZON))
    """k of the k-step shield: an action is blocked where its chance of an unsafe landing within k steps, when
    every later step takes the safest action (``R_k``, bounded value iteration over the model's predictions and,
    for the band, their worst case), exceeds ``risk``; a fallback runs the action of least ``R_k``. 1 is the
    paper's one-step rule (docs/METHOD.md; ``fearfield_skrl/shield/horizon.py``)."""

    fallback_distance: bool = setting(False, BOOLEAN)
    """Where no action has ``T' = 1`` (a fallback), among the safest actions present (the least ``R_k`` where
    the shield ranks by risk, the best tier for the paper's one-step regression shield) run one whose predicted
    landing is farthest, in moves with walls respected, from the nearest unsafe tile; the Q-values and the
    random tie-break then decide as before. False is the paper's rule: the Q-values alone break the tie
    (docs/METHOD.md §9)."""

    detector: str = setting("auto", one_of(*DETECTORS))
    """How Algorithm 1 line 2 tells a stale model: ``"mismatch"`` (the paper's: the predicted tile is
    farther than lambda from the landing), ``"likelihood"`` (a CUSUM of the landings' log-likelihood ratios
    under the model, alarming at ``log(1 / false_alarm_rate)``; probabilistic models only) or ``"auto"``:
    the likelihood for a probabilistic model, the mismatch for the regression one."""

    false_alarm_rate: float = setting(1e-3, number_in(0, 1, low_open=True, high_open=True))
    """The likelihood detector's false alarms on dynamics the model predicts right: at most one in
    ``1 / false_alarm_rate`` steps on average."""

    model_max_stride: int = setting(2, int_in(1, MAX_STRIDE))
    """The longest move a probabilistic model has a class for (``1 + 4 * model_max_stride`` classes, at most
    64: a landing's classes are an int64 bit set). A landing no class explains (a longer move) is an alarm at
    once and widens the band onto every class."""

    move_set: str = setting("axes", one_of(*MOVE_SETS))
    """The probabilistic models' move classes, offsets in the action's own frame: ``"axes"``, stay or 1 ..
    ``model_max_stride`` tiles forward, left, back or right (strides and slips); ``"displacements"``, every
    offset within ``displacement_radius`` tiles in both directions (``(2r + 1)^2`` classes: strides, slips,
    winds and diagonal moves). Each lands clipped at the border, row and column apart, as the env clips. The
    regression model has no classes and ignores it (docs/METHOD.md §6 says what each model can represent)."""

    displacement_radius: int | str = setting("auto", DISPLACEMENT_RADIUS)
    """The reach of ``move_set="displacements"`` in tiles (Chebyshev). A landing beyond the classes a model
    uses has probability 0: an alarm at once. ``"auto"``: the models use radius 1 at first, and a retrain whose
    buffer holds such a landing extends them to the radius that explains it, up to 3 (a landing beyond 3 stays
    unexplained: the alarm, and the band onto every class). An int fixes the radius: a retrain whose buffer
    holds a landing beyond it is an error naming this field and the landing."""

    count_prior: float = setting(10.0, number_in(0, float("inf"), low_open=True, high_open=True))
    """The count model's Dirichlet prior: this many pseudo-counts per (tile, action), on the stride-1 move
    but for a 1 % share spread over the other classes."""

    unsafe_tiles: str = setting("H", UNSAFE_TILES)
    """The map's letters of unsafe tiles, those the shield keeps the robot out of and the counters count
    (``"H"``: the holes; a map for the shield may carry other letters, as ``"C"`` for a cliff). Whatever the
    map says, a step whose ``infos["cost"]`` is above 0 counts as unsafe too."""

    desc: list[str] | None = None
    """The map (list of strings over ``S F H G W``, ``W`` an inner wall, and the letters of ``unsafe_tiles``)
    whose unsafe tiles and walls the shield knows; required unless ``method == "q_learning"``. :meth:`for_env`
    and :func:`map_from_env` read it from any Frozen Lake env (and from
    :class:`~fearfield_skrl.envs.CliffWalkingMap`)."""

    oracle: TrueDynamics | None = setting(None, ORACLE)
    """What ``model="oracle"`` knows: the env's true dynamics, episode by episode (:func:`true_dynamics_of`;
    :meth:`for_env` sets it). The agent counts each env's episodes from its first step to tell which one
    holds, so an env whose schedule restarts (a seeded reset) mid-run is not followed."""

    autoreset_mode: str = setting("auto", one_of(*AUTORESET_CHOICES))
    """How the env starts a new episode: ``"next_step"`` (Gymnasium's vector default: the transition after an
    episode end is a reset, not learned), ``"same_step"`` (the next episode's first observation comes with the
    end; the true landing is ``infos["final_obs"]``), ``"disabled"`` (every transition is real, e.g. a single
    env that skrl's trainer resets) or ``"auto"``, decided by the agent (``agent.autoreset_mode``): a single
    env's plain infos are ``"disabled"``; a vector env's mode is read at its first episode end (before it, every
    mode reads a step alike): ``"same_step"`` if the infos carry ``final_obs``, else ``"next_step"`` if they are
    a Gymnasium vector env's (every key ``k`` with its ``_k``), else ``"same_step"`` without ``final_obs``
    (an env that resets in place and keeps no landing, as Isaac Lab's: learned as skrl does). A vector env with
    autoreset disabled cannot be told apart at an end: set ``"disabled"``. :meth:`for_env` reads the mode from
    ``metadata["autoreset_mode"]``."""

    exploration: str = setting("agent", one_of(*EXPLORATIONS))
    """Who proposes the action the shield filters: ``"agent"`` (the paper's schedule: epsilon at a trial's
    step t is ``max(epsilon_floor, epsilon_start - epsilon_decay * t)``, per-trial random streams) or
    ``"policy"`` (the skrl policy model's own ``act``, e.g. skrl's epsilon-greedy model with its epsilon)."""

    adapt_in_eval: bool = setting(True, BOOLEAN)
    """In evaluation (skrl's ``trainer.eval()``) the Q-table is frozen; with True the shield still adapts its
    model (Algorithm 1: mismatches, retraining, the Fear Field), as a deployed shield must notice a shift;
    with False the model and T' are frozen too. Blocking and counters work in both cases."""

    discount_factor: float = setting(0.999, number_in(0, 1))
    """gamma (Table 1)."""

    learning_rate: float = setting(0.4, number_in(0, 1, low_open=True))
    """alpha, the Q-table's learning rate (Table 1)."""

    epsilon_start: float = setting(0.4, number_in(0, 1))
    """Exploration rate at a trial's first step (Table 1)."""

    epsilon_decay: float = setting(5e-5, number_in(0, 1))
    """Linear decrease of epsilon per timestep of the trial (Table 1: -5e-5)."""

    epsilon_floor: float = setting(0.0, number_in(0, 1))
    """Lowest epsilon."""

    shield_penalty: float = setting(-10.0, NON_POSITIVE)
    """Learning reward of a proposal blocked because its predicted tile is unsafe (Table 1)."""

    fear_field_penalty: float = setting(-2.0, NON_POSITIVE)
    """Learning reward of a proposal blocked because its predicted tile is in the Fear Field (Table 1)."""

    hidden_units: int = setting(12, POSITIVE_INT)
    """Hidden layer of the dynamics model, 1-H-1 (Table 1: 12)."""

    buffer_size: int = setting(1000, POSITIVE_INT)
    """Retraining buffer: the last this many transitions (Table 1)."""

    batch_size: int = setting(6, POSITIVE_INT)
    """Minibatch of the model's training (Table 1)."""

    epochs: int = setting(100, POSITIVE_INT)
    """Epochs of each model training call (Table 1)."""

    model_learning_rate: float = setting(1e-3, number_in(0, 1, low_open=True))
    """Adam's learning rate for the dynamics model (Table 1)."""

    n_dataset: int = setting(1000, POSITIVE_INT)
    """Steps between retrains while adapting (Table 1)."""

    n_steps: int = setting(800, POSITIVE_INT)
    """Matching predictions in a row that end adapting (Table 1)."""

    mismatch_threshold: float = setting(0.0, NON_NEGATIVE)
    """lambda: a prediction mismatches when reached and predicted tiles are farther apart (Table 1: 0)."""

    mismatch_window: int = setting(1, POSITIVE_INT)
    """Detection over a window: adapting starts when the share of mismatches among a trial's last this
    many steps exceeds ``mismatch_rate``, and the release counts steps at or below it. The default (1,
    with rate 0) is Algorithm 1's: one mismatch starts adapting, ``n_steps`` matches in a row end it."""

    mismatch_rate: float = setting(0.0, number_in(0, 1, high_open=True))
    """The share of mismatches in the window that counts as a shift (not noise); see ``mismatch_window``."""

    release_evidence: str = setting("informative", one_of(*RELEASE_EVIDENCE))
    """Which steps count as evidence for Algorithm 1's detector: ``"informative"`` (the default): a match
    counts (towards the ``n_steps`` that release the band, and into the window an alarm is raised from) only
    if the step could have shown a mismatch, i.e. some stride of its move lands farther than lambda from the
    prediction (not a move into, or next to, the border ahead: every stride lands on the same tile there);
    a mismatch always counts. ``"all"`` is the paper's rule (every step is compared, a wall hit's match
    included), which ``configs/paper.yaml`` pins; ROBUSTNESS.md measured both over 23 envs."""

    release_requires_retrain: bool = setting(False, BOOLEAN)
    """Hold the band until the model was retrained since adapting started (the paper's rule, False,
    releases after ``n_steps`` matches whether or not the model was ever corrected; such releases are
    counted as ``releases_without_retrain``)."""

    release_on_retrain: bool = setting(False, BOOLEAN)
    """End adapting (release the band, width 0) at the first retrain instead of after ``n_steps`` matches: a
    band that trusts its first retrained model, whether or not it is right. Not Algorithm 1 (False); the
    fidelity study in REPRODUCE.md runs it as a reading of the paper's "sometimes the retrained NN model is
    not accurate enough"."""

    fear_field_width: str = setting("max", one_of(*FEAR_FIELD_WIDTHS))
    """The Fear Field's width while adapting: ``"max"``, the worst prediction error seen (Algorithm 1), or
    ``"quantile"``, the ``width_quantile`` quantile of the mismatching errors seen while adapting (the last
    ``buffer_size`` of them), which one outlier cannot widen. ``"conformal"``: adaptive conformal inference
    (Gibbs & Candes 2021), the quantile of every prediction error seen while adapting (the last
    ``buffer_size``) at a running level that steers the share of landings outside the band to
    ``conformal_miscoverage`` (docs/METHOD.md §9; the regression model only). ``"static"`` is a baseline, not
    Algorithm 1: the band is on at every step with the fixed width ``static_width``, adapting or not (the model
    still adapts as the Shield's does), which tells the Fear Field's adaptivity from plain caution (the
    regression model only)."""

    static_width: float = setting(1.0, number_in(0, float("inf"), low_open=True, high_open=True))
    """The band's width with ``fear_field_width="static"``, in tiles (1: a stride-2 move's error)."""

    width_quantile: float = setting(0.9, number_in(0, 1))
    """The quantile of ``fear_field_width="quantile"`` (1 gives the max)."""

    conformal_miscoverage: float = setting(0.1, number_in(0, 1, low_open=True, high_open=True))
    """alpha of ``fear_field_width="conformal"``: the long-run share of a trial's landings while adapting that
    fall outside the band (farther from the prediction than the width in force)."""

    conformal_step: float = setting(0.005, number_in(0, 1, low_open=True))
    """gamma of ``fear_field_width="conformal"``: each landing moves the running level ``alpha_t`` by
    ``gamma (alpha - miss)`` (capped at 1); over ``T`` steps the share of misses never exceeds
    ``alpha + (alpha + gamma) / (gamma T)``, and while the cap never acts it is within
    ``(max(alpha, 1 - alpha) + gamma) / (gamma T)`` of ``alpha``. Larger follows a change sooner, smaller holds
    the width steadier."""

    hazard_memory: bool = setting(False, BOOLEAN)
    """Block an action the trial's own unsafe outcomes say is unsafe, whatever the model says: per (tile,
    action), the visits and unsafe outcomes since the model last changed, combined with the model's risk as a
    Beta posterior (docs/METHOD.md §8). Off in the paper's method (False)."""

    hazard_prior_strength: float = setting(10.0, number_in(0, float("inf"), low_open=True, high_open=True))
    """Hazard memory's prior: this many pseudo-visits at the model's risk (clipped to [0.01, 0.99])."""

    hazard_confidence: float = setting(0.95, number_in(0.5, 1, high_open=True))
    """Hazard memory blocks an action that failed where the posterior probability that its risk exceeds both
    ``risk`` and the model's own risk is above this."""

    hazard_forgets: str = setting("retrain", one_of(*HAZARD_FORGETS))
    """When hazard memory empties a (tile, action)'s outcomes: at every retrain of its trial (``"retrain"``);
    only at a retrain that changes the model's predicted landing of that (tile, action) (``"changed"``), so that a
    move the retrained model still predicts as before keeps the failures that contradict it; or as ``"changed"``
    and, besides, all of the trial's when an alarm starts adapting (``"alarm"``: the detector saw the dynamics
    change, so the outcomes before were of the old dynamics and no longer weigh against a new failure)."""

    health_window: int = setting(3000, NON_NEGATIVE_INT)
    """The health monitor's window, in a trial's steps (0: no monitor): it warns once per trial
    (``ShieldHealthWarning``) where fallbacks, the band or unsafe events on allowed actions show the shield
    failing (docs/METHOD.md §8)."""

    pretrain_samples: int = setting(1000, POSITIVE_INT)
    """Samples of uniform random actions at stride 1 the model is pretrained on."""

    pretrain_max_rounds: int = setting(10, POSITIVE_INT)
    """Pretraining rounds on the same data until all actions are predicted exactly (the paper's: 10)."""

    pretrain_max_starts: int = setting(10, POSITIVE_INT)
    """Fresh starts of pretraining: a model still inexact after ``pretrain_max_rounds`` rounds is initialised
    again from the next draw of its trial's stream (deterministic), at most this many starts in all; then
    the run stops with an error naming the trial and the seed."""

    seed: int | None = setting(None, SEED)
    """Base seed; env ``i`` runs trial ``first_trial + i`` with random streams from ``(seed, trial)``.
    ``None``: drawn from torch's global generator when the agent is made, so ``skrl.utils.set_seed``
    governs it."""

    first_trial: int = setting(0, NON_NEGATIVE_INT)
    """Trial index of env 0 (re-run trial ``K`` alone as a 1-env batch with ``first_trial = K``)."""

    random_timesteps: int = setting(0, NON_NEGATIVE_INT)
    """A trial's first this many steps propose uniformly random actions (counted per trial)."""

    learning_starts: int = setting(0, NON_NEGATIVE_INT)
    """A trial's Q-table updates start at its step this (counted per trial)."""

    def __setattr__(self, name: str, value: Any) -> None:
        names = {f.name for f in dataclasses.fields(self)}
        if name not in names:
            close = difflib.get_close_matches(name, sorted(names), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise AttributeError(f"{type(self).__name__} has no field {name!r}{hint}")
        value = _as_python(value)
        rule = rules_of(type(self)).get(name)
        if rule is not None:
            rule.check(name, value)
        if name == "desc" and value is not None:
            validate_map(value, self.__dict__.get("unsafe_tiles", "H"))
            value = [str(row) for row in value]
        if name == "unsafe_tiles" and self.__dict__.get("desc") is not None:  # the map must still read
            validate_map(self.desc, value)
        if name in ("detector", "model") and "model" in self.__dict__:  # a likelihood needs probabilities
            detector = value if name == "detector" else self.__dict__.get("detector", "auto")
            model = value if name == "model" else self.model
            _check_detector(detector, model)
        if name in ("fear_field_width", "model") and "fear_field_width" in self.__dict__:
            width = value if name == "fear_field_width" else self.fear_field_width
            model = value if name == "model" else self.__dict__.get("model", "regression")
            _check_static_band(width, model)
        if name in ("epsilon_floor", "epsilon_start"):  # the cross-field rule, whenever either is set
            floor = value if name == "epsilon_floor" else self.epsilon_floor
            start = value if name == "epsilon_start" else self.epsilon_start
            if floor > start and "epsilon_floor" in self.__dict__:
                raise ValueError(f"epsilon_floor ({floor}) must not exceed epsilon_start ({start})")
        object.__setattr__(self, name, value)
        object.__setattr__(self, "_changes", self.changes + 1)

    @property
    def changes(self) -> int:
        """How many times a field was set: an agent rereads its settings only when this moved."""
        return self.__dict__.get("_changes", 0)

    def __post_init__(self) -> None:
        _check_detector(self.detector, self.model)
        _check_static_band(self.fear_field_width, self.model)
        _check_oracle(self.model, self.method)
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
        """This config for ``env`` (raw Gymnasium, Gymnasium vector or skrl-wrapped): the map, its unsafe letters
        (an env's ``unsafe_tiles`` attribute, where it declares one) and the autoreset mode.

        ``desc`` is read with :func:`map_from_env` (required for the shielded methods, optional for
        ``"q_learning"``); ``autoreset_mode`` from a vector env's ``metadata["autoreset_mode"]``
        (``"disabled"`` for a single env, which skrl's trainer resets itself). A vector env that does not
        declare its mode is an error: pass ``autoreset_mode=`` yourself. ``values`` set any other field
        and take precedence.
        """
        resolved = dict(values)
        declared = unsafe_tiles_of(env)
        if declared is not None:
            resolved.setdefault("unsafe_tiles", declared)
        unsafe = resolved.get("unsafe_tiles", "H")
        if resolved.get("desc") is not None:
            check_same_grid(resolved["desc"], env, unsafe)
        if "desc" not in resolved:
            try:
                resolved["desc"] = map_from_env(env)
                validate_map(resolved["desc"], unsafe)
            except ValueError:  # not a lake: fine without a shield
                if resolved.get("method", cls.method) != "q_learning":
                    raise
                resolved.pop("desc", None)
        if "autoreset_mode" not in resolved:
            resolved["autoreset_mode"] = autoreset_mode_of(env)
        if resolved.get("model") == "oracle" and resolved.get("oracle") is None:
            resolved["oracle"] = true_dynamics_of(env)
        return cls(**resolved)


def _check_detector(detector: str, model: str) -> None:
    if detector == "likelihood" and model == "regression":
        raise ValueError(
            "detector='likelihood' needs a probabilistic model (model='categorical' or 'counts'); the "
            "regression model predicts one tile, with no likelihood to test"
        )


def _check_oracle(model: str, method: str) -> None:
    if model == "oracle" and method not in ("shield", "q_learning"):
        raise ValueError(
            f"model='oracle' needs method='shield' (got {method!r}): the oracle knows the dynamics, so it has no "
            "band to widen and nothing to adapt"
        )


def _check_static_band(width: str, model: str) -> None:
    if width in ("static", "conformal") and model != "regression":
        raise ValueError(
            f"fear_field_width={width!r} needs model='regression' (got model={model!r}); a probabilistic "
            "model's band is the total variation of its classes, not a width in tiles"
        )


ShieldCfg.__doc__ = (
    (ShieldCfg.__doc__ or "")
    + "\n\nRange of each field (its rule's words):\n\n"
    + "\n".join(f"- ``{name}``: {rule.description}" for name, rule in rules_of(ShieldCfg).items())
)
