"""The hole-concentration report's count, on hand-made hole rows."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

from hole_concentration import concentration


def hole(trial: int, tile: int, action: int, predicted: int, landed: int, width: float, fallback: bool, cause: str):
    return {"trial": str(trial), "tile": str(tile), "action": str(action), "predicted_tile": str(predicted),
            "landed_tile": str(landed), "width": str(width), "fallback": str(fallback), "cause": cause}  # fmt: skip


def test_the_top_move_its_share_trials_band_and_fallbacks_are_counted_by_hand():
    rows = [
        hole(0, 0, 2, 2, 1, 0.00, False, "after_release"),
        hole(0, 0, 2, 2, 1, 0.05, False, "after_release"),  # the band at the bound: not below it
        hole(1, 0, 2, 2, 1, 0.04, True, "fallback"),
        hole(1, 0, 2, 1, 1, 0.00, False, "blind"),  # the same tile and action, another prediction: another move
        hole(2, 5, 1, 6, 7, 0.30, False, "stale_model"),
    ]
    c = concentration(rows, risk=0.05)
    assert c.move == ("0", "2", "2", "1")
    assert (c.holes, c.total, c.trials, c.most_in_one_trial) == (3, 5, 2, 2)
    assert (c.below_risk, c.fallbacks) == (2, 1)
    assert c.causes == {"after_release": 2, "fallback": 1}
