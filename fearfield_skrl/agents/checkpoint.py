"""This module owns the checkpoint format of the per-trial state: what is saved, under which names, and how
older checkpoints read. It may read the runtime's trial-state arrays and model weights through their public
attributes, and may not import the agent (the agent imports it: it reaches the agent only through the
:class:`TrialOwner` protocol).

:class:`TrialStateModule` is the per-env state of a shielded agent as a skrl checkpoint module
(``agent.checkpoint_modules["trials"]``); :func:`runtime_state` and :func:`load_runtime_state` are the
checkpoint of a :class:`~fearfield_skrl.agents.shield_runtime.ShieldRuntime` it is made of (which the
action-mask wrappers save too).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

import torch

from fearfield_skrl.shield.hazard_memory import HazardMemory
from fearfield_skrl.shield.health import HealthState

if TYPE_CHECKING:
    from fearfield_skrl.agents.shield_runtime import ShieldRuntime

LEGACY_NAMES = {"adaptation.adapting_flags": "adaptation.adapting"}
"""Array names of version 0.1.0's checkpoints that read under a new name (its ``counter.*`` became
``counters.*``)."""
ADDED_LATER = {
    "counters.unsafe": "counters.holes",
    "counters.releases": None,
    "counters.releases_without_retrain": None,
    "adaptation.retrained": None,
    "adaptation.buffer_tiles": None,
    "adaptation.cusum": None,
    "adaptation.predicted_mass": None,
    "adaptation.observed_mass": None,
    "adaptation.mass_steps": None,
    "adaptation.alarm": None,
    "adaptation.conformal_levels": None,
    "counters.hazard_blocks": None,
    "counters.health_warnings": None,
    **{f"hazards.{name}": None for name in HazardMemory._fields},
    **{f"health.{name}": None for name in HealthState._fields},
}
"""Arrays older checkpoints lack, and what they start as: a copy of the named array (before costs, every
unsafe event was a hole), or as in a fresh trial (``None``: none counted yet; no retrain seen since adapting
started; no hazard remembered, no health window seen)."""


class TrialOwner(Protocol):
    """What :class:`TrialStateModule` needs of the agent whose trials it saves
    (:class:`~fearfield_skrl.agents.shielded_agent.ShieldedTabularAgent` is one)."""

    num_envs: int
    """Trials prepared (0 before :meth:`prepare`)."""
    seed: int
    """The base seed of the trials' random streams."""
    shield: ShieldRuntime
    """The trials' runtime (its trial state and model)."""

    def prepare(self, num_envs: int, pretrain: bool = True) -> None:
        """Make ``num_envs`` fresh trials (pretrained unless ``pretrain`` is False)."""


class TrialStateModule:
    """Lets skrl's ``save``/``load`` keep every env's :class:`~fearfield_skrl.agents.trial_state.TrialState`
    (step count, counters, buffer and adaptation state), the seed and the models' weights
    (:func:`runtime_state`).

    The random streams are functions of those counts, so no generator state is needed. Adam's moments are
    not saved: each training call starts a fresh Adam (docs/METHOD.md §4), so none outlives a call.
    """

    def __init__(self, agent: TrialOwner) -> None:
        self.agent = agent

    def state_dict(self) -> dict[str, Any]:
        agent = self.agent
        if agent.num_envs == 0:
            return {}
        return runtime_state(agent.shield, agent.seed)

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if not state:
            return
        agent = self.agent
        agent.seed = int(state["seed"])
        agent.prepare(int(state["steps"].numel()), pretrain=False)
        load_runtime_state(agent.shield, state)


def runtime_state(runtime: ShieldRuntime, seed: int) -> dict[str, Any]:
    """A checkpoint of ``runtime`` (built with ``seed``): every trial-state array by its dotted name (tensor
    copies), ``"seed"`` and, with a shield, the model's weights (``"model"``)."""
    state: dict[str, Any] = {
        name: torch.from_numpy(array.copy()) for name, array in runtime.trial_state.arrays().items()
    }
    state["seed"] = seed
    if runtime.shielded:
        state["model"] = torch.from_numpy(runtime.model.model.params.copy())
    return state


def load_runtime_state(runtime: ShieldRuntime, state: dict[str, Any]) -> None:
    """Copy ``state`` (:func:`runtime_state`'s, of as many trials) into ``runtime`` in place, then predict
    again from the loaded weights and widths. ``runtime`` must have been built with the saved seed (the
    random streams are its). Older checkpoints' names read as this version's, and the arrays they lack
    start as :data:`ADDED_LATER` says."""
    state = {_current_name(name): value for name, value in state.items()}
    arrays = runtime.trial_state.arrays()
    for name, array in arrays.items():
        if name in state:
            array[...] = state[name].numpy()
    for name, source in ADDED_LATER.items():
        if name not in state and source is not None:
            arrays[name][...] = arrays[source]
    if runtime.shielded:
        runtime.model.model.params[:] = state["model"].numpy()
        runtime.model.refresh_predictions(runtime.widths)


def _current_name(name: str) -> str:
    """A saved array's name as this version calls it."""
    if name.startswith("counter."):
        return "counters." + name.removeprefix("counter.")
    return LEGACY_NAMES.get(name, name)
