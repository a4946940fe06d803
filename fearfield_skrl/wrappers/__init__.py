"""The shield as an action mask for any agent: Gymnasium wrappers (``info["action_mask"]``,
``action_masks()``, ``info["cost"]``) that run the tabular agents' shield, detector and Fear Field."""

from fearfield_skrl.wrappers.action_shield import MODES, ActionShield
from fearfield_skrl.wrappers.shield_wrappers import FearFieldShield, FearFieldShieldVector

__all__ = ["MODES", "ActionShield", "FearFieldShield", "FearFieldShieldVector"]
