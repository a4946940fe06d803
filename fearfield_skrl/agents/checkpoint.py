"""The per-env state of a shielded agent as a skrl checkpoint module (``agent.checkpoint_modules["trials"]``)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import torch

from fearfield_skrl.shield.adaptation import Adaptation

if TYPE_CHECKING:
    from fearfield_skrl.agents.shielded_agent import ShieldedTabularAgent

STATE_ARRAYS = ("steps", "after_reset")
"""Per-env arrays of the agent saved as they are, besides its counters, adaptation state and models."""


class TrialStateModule:
    """Lets skrl's ``save``/``load`` keep every env's step count, counters, model, buffer and adaptation state.

    The random streams are functions of those counts, so no generator state is needed. Adam's moments are
    not saved: each training call starts a fresh Adam (docs/METHOD.md §4), so none outlives a call.
    """

    def __init__(self, agent: ShieldedTabularAgent) -> None:
        self.agent = agent

    def state_dict(self) -> dict[str, Any]:
        agent = self.agent
        if agent.num_envs == 0:
            return {}
        state: dict[str, Any] = {name: torch.from_numpy(getattr(agent, name).copy()) for name in STATE_ARRAYS}
        state.update({f"counter.{name}": torch.from_numpy(value.copy()) for name, value in agent.counters.items()})
        state.update({f"adaptation.{name}": value for name, value in agent.adaptation.state_dict().items()})
        state["seed"] = agent.seed
        if agent.shielded:
            state["model"] = torch.from_numpy(agent.shield_model.model.params.copy())
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if not state:
            return
        agent = self.agent
        num_envs = int(state["steps"].numel())
        agent.seed = int(state["seed"])
        agent.prepare(num_envs, pretrain=False)
        for name in STATE_ARRAYS:
            getattr(agent, name)[...] = state[name].numpy()
        for name, value in agent.counters.items():
            value[...] = state[f"counter.{name}"].numpy()
        agent.adaptation.load_state_dict({name: state[f"adaptation.{name}"] for name in Adaptation.STATE_NAMES})
        if agent.shielded:
            agent.shield_model.model.params[:] = state["model"].numpy()
            agent.shield_model.refresh_predictions(agent.adaptation.widths)
