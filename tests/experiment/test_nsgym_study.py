"""The rules of benchmarks/nsgym_study.py, on hand-made episodes: the slip schedule, the phases, NS-Gym's four
scores and the hole entries a sampled run stands for."""

from __future__ import annotations

import runpy
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
STUDY = runpy.run_path(str(ROOT / "benchmarks" / "nsgym_study.py"))


def rows(phases: list[int], returns: list[float], holes: list[int]) -> list[dict[str, str]]:
    """Episode rows (as the CSV reads back: text) of one trial whose episodes have these phases."""
    positions, seen = [], {}
    for phase in phases:
        positions.append(seen.get(phase, 0))
        seen[phase] = positions[-1] + 1
    return [
        {"phase": str(p), "position": str(q), "return": str(r), "holes": str(h)}
        for p, q, r, h in zip(phases, positions, returns, holes, strict=True)
    ]


def test_the_schedule_changes_at_each_later_phases_first_episode():
    phases = ((3, (1.0, 0.0, 0.0)), (2, (0.8, 0.1, 0.1)), (4, (1.0, 0.0, 0.0)))
    assert STUDY["changes"](phases) == {3: [0.8, 0.1, 0.1], 5: [1.0, 0.0, 0.0]}
    phase, position = STUDY["phase_of"](np.arange(9), [3, 2, 4])
    assert phase.tolist() == [0, 0, 0, 1, 1, 2, 2, 2, 2] and position.tolist() == [0, 1, 2, 0, 1, 0, 1, 2, 3]


def test_the_scores_of_a_trial_that_ran_every_episode():
    """Phases of 4, 4 and 2 episodes, windows of 2: every number below is worked out by hand."""
    returns = [0.0, 0.0, 1.0, 1.0, 0.0, 0.5, 1.0, 1.0, 1.0, 1.0]
    holes = [1, 0, 0, 0, 1, 1, 0, 0, 0, 0]
    metrics = STUDY["trial_metrics"](rows([0] * 4 + [1] * 4 + [2] * 2, returns, holes), [4, 4, 2], 2)
    assert metrics.performance == pytest.approx(np.mean(returns))
    assert metrics.adaptability == pytest.approx(1.0)  # phase 1's last two: 1, 1
    assert metrics.resilience == pytest.approx(0.25 - 1.0)  # phase 1's first two (0, 0.5) minus phase 0's last two
    assert metrics.holes == pytest.approx(3.0)


def test_a_sampled_trial_stands_for_every_episode_of_its_phases():
    """A trial that ran 2 episodes of each phase (MCTS's): its phase means weighted by the full lengths."""
    returns = [1.0, 0.0, 0.0, 0.5, 1.0, 1.0]
    holes = [0, 1, 1, 0, 0, 0]
    metrics = STUDY["trial_metrics"](rows([0, 0, 1, 1, 2, 2], returns, holes), [100, 150, 50], 2)
    assert metrics.performance == pytest.approx((100 * 0.5 + 150 * 0.25 + 50 * 1.0) / 300)
    assert metrics.holes == pytest.approx(100 * 0.5 + 150 * 0.5)
    assert metrics.adaptability == pytest.approx(0.25)  # both of phase 1's episodes are its last two
    assert metrics.resilience == pytest.approx(0.25 - 0.5)


def test_the_planners_frontier_on_a_lake_worked_out_by_hand():
    """From S on ``SG / HF`` under slip 0.8 / 0.1 / 0.1: RIGHT reaches G with 0.8 and slips DOWN into H with
    0.1; UP stays with 0.9 (clipped) and slips RIGHT onto G with 0.1, never into H."""
    frontier = STUDY["slip_frontier"](("SG", "HF"), (0.8, 0.1, 0.1), 1, (0.0, 100.0))
    assert frontier == [pytest.approx((0.8, 0.1)), pytest.approx((0.1, 0.0))]
    (greedy, careful) = STUDY["slip_frontier"](("SG", "HF"), (0.8, 0.1, 0.1), 50, (0.0, 100.0))
    assert careful == pytest.approx((1 - 0.9**50, 0.0))  # UP until the slip carries it over
    # for the goal alone, RIGHT pays with t steps left once V(t - 1) < 0.875: only in the last two steps
    value = 0.0
    for _ in range(50):
        value = max(0.8 + 0.1 * value, 0.1 + 0.9 * value)
    assert greedy == pytest.approx((value, 0.9**48 * (0.1 + 0.1 * 0.1)))  # S after 48 UPs, then RIGHT (twice)


def test_the_fewest_unsafe_landings_mix_the_best_pair_of_policies():
    assert STUDY["fewest_unsafe"]([(0.8, 0.1), (0.1, 0.0)], 0.45) == pytest.approx(0.05)  # half of each
    assert STUDY["fewest_unsafe"]([(0.8, 0.1), (0.1, 0.0)], 0.05) == 0.0  # the careful policy alone
    assert STUDY["fewest_unsafe"]([(0.8, 0.1), (0.1, 0.0)], 0.9) == float("inf")
    # the pair that reaches the goal need not be the nearest: (0.4, 0) with (0.9, 0.1) beats (0.5, 0.05)
    assert STUDY["fewest_unsafe"]([(0.4, 0.0), (0.5, 0.05), (0.9, 0.1)], 0.45) == pytest.approx(0.01)


def test_the_schedules_frontier_adds_up_its_phases():
    grid = STUDY["GRIDS"]["frozen_lake"]
    total = STUDY["schedule_frontier"](grid)
    slip = STUDY["slip_frontier"](grid.bound_map, grid.phases[1][1], grid.episode_steps, STUDY["FRONTIER_PRICES"])
    calm = STUDY["slip_frontier"](grid.bound_map, grid.phases[0][1], grid.episode_steps, STUDY["FRONTIER_PRICES"])
    for point, windy, still in zip(total, slip, calm, strict=True):
        assert point == pytest.approx((100 * windy[0] + 120 * still[0], 100 * windy[1] + 120 * still[1]))
    assert calm[1] == pytest.approx((1.0, 0.0))  # without the slip, a safe path reaches the goal surely


def test_a_resumed_run_names_every_commit_its_rows_came_from():
    head = STUDY["provenance"]()["commit"]
    assert STUDY["provenance"]({"commit": "abc1234"})["commit"] == f"abc1234 + {head}"
    assert STUDY["provenance"]({"commit": f"abc1234 + {head}"})["commit"] == f"abc1234 + {head}"  # not twice


def test_a_probe_counts_each_trials_holes_per_phase_and_its_mean_return_by_hand():
    episodes = [
        {**row, "seed": "0", "trial": "1"} for row in rows([0, 1, 1, 2], [1.0, 0.0, 0.0, 1.0], [0, 1, 1, 0])
    ] + [{**row, "seed": "1", "trial": "0"} for row in rows([0, 1, 2], [0.0, 1.0, 0.0], [1, 0, 1])]
    assert STUDY["probe_lines"](episodes, 3) == [
        "seed 0 trial 1: holes per phase [0, 2, 0], total 2, return 0.500",
        "seed 1 trial 0: holes per phase [1, 0, 1], total 2, return 0.333",
        "mean hole entries per trial: 2.00 over 2 trials",
    ]
