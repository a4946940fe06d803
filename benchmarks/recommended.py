"""The recommended settings, fixed before the hard-env suite ran (SAFETY.md) and read by every study that runs them
(the hard-env suite, the robustness benchmark, MaskablePPO after a wind, NS-Gym).

They are the defaults of the additions issue 32 made, switched on: the displacement model (its radius grows from
1 as landings need), hazard memory, and the health monitor at its default window, on the Fear Field.
"""

from __future__ import annotations

RECOMMENDED = {"agent.move_set": "displacements", "agent.hazard_memory": True, "agent.health_window": 3000}
"""The recommended settings as a run config's agent keys, over either probabilistic model (``agent.model``)."""
RECOMMENDED_MODEL = "categorical"
"""The model the recommended settings run on (the count model is its tabular variant, tried beside it)."""
RECOMMENDED_SHIELD = {"model": RECOMMENDED_MODEL, **{key.removeprefix("agent."): v for key, v in RECOMMENDED.items()}}
"""The recommended settings as shield fields (``ShieldCfg``'s, which the wrapper and the agents take)."""
