"""The per-env state of a shielded agent as a skrl checkpoint module (``agent.checkpoint_modules["trials"]``)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import torch

if TYPE_CHECKING:
    from fearfield_skrl.agents.shielded_agent import ShieldedTabularAgent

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
}
"""Arrays older checkpoints lack, and what they start as: a copy of the named array (before costs, every
unsafe event was a hole), or zeros (``None``: none counted yet; no retrain seen since adapting started)."""


class TrialStateModule:
    """Lets skrl's ``save``/``load`` keep every env's :class:`~fearfield_skrl.agents.trial_state.TrialState`
    (step count, counters, buffer and adaptation state), the seed and the models' weights.

    The random streams are functions of those counts, so no generator state is needed. Adam's moments are
    not saved: each training call starts a fresh Adam (docs/METHOD.md §4), so none outlives a call.
    """

    def __init__(self, agent: ShieldedTabularAgent) -> None:
        self.agent = agent

    def state_dict(self) -> dict[str, Any]:
        agent = self.agent
        if agent.num_envs == 0:
            return {}
        state: dict[str, Any] = {
            name: torch.from_numpy(array.copy()) for name, array in agent.trial_state.arrays().items()
        }
        state["seed"] = agent.seed
        if agent.shielded:
            state["model"] = torch.from_numpy(agent.shield_model.model.params.copy())
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if not state:
            return
        state = {_current_name(name): value for name, value in state.items()}
        agent = self.agent
        agent.seed = int(state["seed"])
        agent.prepare(int(state["steps"].numel()), pretrain=False)
        arrays = agent.trial_state.arrays()
        for name, array in arrays.items():
            if name in state:
                array[...] = state[name].numpy()
        for name, source in ADDED_LATER.items():
            if name not in state and source is not None:
                arrays[name][...] = arrays[source]
        if agent.shielded:
            agent.shield_model.model.params[:] = state["model"].numpy()
            agent.shield_model.refresh_predictions(agent.widths)


def _current_name(name: str) -> str:
    """A saved array's name as this version calls it."""
    if name.startswith("counter."):
        return "counters." + name.removeprefix("counter.")
    return LEGACY_NAMES.get(name, name)
