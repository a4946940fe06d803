"""The recommended settings in the forms the studies take them, read from their one record: the ``recommended``
variant of ``configs/robust.yaml`` (:func:`fearfield_skrl.presets.preset_settings`). They were fixed before the
hard-env suite ran (SAFETY.md) and are read by every study that runs them (the hard-env suite, the robustness
benchmark, MaskablePPO after a wind, NS-Gym).

They are the defaults of the additions issue 32 made, switched on: the displacement model (its radius grows from
1 as landings need), hazard memory, and the health monitor at its default window, on the Fear Field.
"""

from __future__ import annotations

from fearfield_skrl.presets import preset_settings

RECOMMENDED_SHIELD = dict(preset_settings("recommended"))
"""The recommended settings as shield fields (``ShieldCfg``'s, which the wrapper and the agents take)."""
RECOMMENDED_MODEL = RECOMMENDED_SHIELD["model"]
"""The model the recommended settings run on (the count model is its tabular variant, tried beside it)."""
RECOMMENDED = {f"agent.{key}": value for key, value in RECOMMENDED_SHIELD.items() if key != "model"}
"""The recommended settings as a run config's agent keys, over either probabilistic model (``agent.model``)."""
