"""The summary numbers on small hand-made episode tables, against hand-computed values."""

import numpy as np
import pytest

from fearfield_skrl.experiment.results.figures import mean_band
from fearfield_skrl.experiment.results.summary import (
    bootstrap_interval,
    convergence_episode,
    pooled_unsafe_rate,
    summarise,
    unsafe_rates,
)
from fearfield_skrl.experiment.results.tables import (
    SHIFT_COLUMNS,
    render_shift_diagnostics,
    render_table2,
    shield_model_of,
)
from fearfield_skrl.experiment.running.config import find_config, load_config, parse_config, read_yaml


def table(method="shield"):
    # trial 0: 5 episodes of 10 steps, a hole in episode 0; trial 1: 5 of 20 steps, a hole in episode 4
    return {
        "method": np.array([method] * 10),
        "trial": np.array([0] * 5 + [1] * 5),
        "episode": np.array(list(range(5)) * 2),
        "steps": np.array([10] * 5 + [20] * 5),
        "hole": np.array([True, False, False, False, False, False, False, False, False, True]),
        "goal": np.array([False, True, True, True, True, True, True, True, True, False]),
        "return": np.zeros(10),
        "shield_blocks": np.array([1] * 10),
        "fear_field_blocks": np.zeros(10, dtype=int),
        "fallbacks": np.zeros(10, dtype=int),
        "retrains": np.array([0] * 9 + [2]),
    }


def test_unsafe_rates_per_trial_and_pooled():
    rows = table()
    np.testing.assert_allclose(unsafe_rates(rows, [0, 1]), [100 * 1 / 50, 100 * 1 / 100])  # 2.0 and 1.0
    assert pooled_unsafe_rate(rows) == pytest.approx(100 * 2 / 150)
    np.testing.assert_allclose(unsafe_rates(rows, [0, 1], start=1, end=4), [0.0, 0.0])
    np.testing.assert_allclose(unsafe_rates(rows, [0, 1], start=4), [0.0, 5.0])  # 1 hole in 20 steps


def test_bootstrap_interval_has_the_width_of_a_95_percent_interval():
    # the mean of 100 values 0..99 has sd 28.87 / 10 = 2.887: a 95 % interval is ~2 x 1.96 x 2.887 = 11.3 wide
    low, high = bootstrap_interval(np.arange(100.0), 20_000, seed=0)
    assert 10.5 < high - low < 12.2 and low < 49.5 < high


def test_bootstrap_interval_of_two_trials():
    # resampled means of (2.0, 1.0) are 1.0, 1.5 or 2.0 with probabilities 1/4, 1/2, 1/4
    assert bootstrap_interval(np.array([2.0, 1.0]), 20_000, seed=0) == (1.0, 2.0)
    assert bootstrap_interval(np.array([3.0, 3.0, 3.0]), 100, seed=0) == (3.0, 3.0)


def test_convergence_episode():
    goals = np.array([False] * 5 + [True] * 10 + [False, True])
    assert convergence_episode(goals, 0, 17) == 5
    assert convergence_episode(goals, 0, 14) is None  # the 10-episode window must lie inside the phase
    assert convergence_episode(goals, 3, 17) == 2  # counted from the phase start
    assert convergence_episode(np.array([True, False, True, True, True]), 0, 5, window=3) == 2
    assert convergence_episode(np.ones(10, dtype=bool), 0, 10) == 0  # a phase exactly one window long


def test_summary_of_a_method():
    summary = summarise(table(), ["shield"], [0, 1], phases=[(0, 2), (2, 5)], episodes=5, resamples=1000, seed=0)
    stats = summary["methods"]["shield"]
    assert stats["unsafe_rate_mean"] == pytest.approx(1.5)
    assert stats["unsafe_rate_std"] == pytest.approx(np.std([2.0, 1.0], ddof=1))
    assert stats["holes"] == 2 and stats["steps"] == 150
    assert stats["trials_without_hole_after_shift_pct"] == 50.0  # trial 0 has no hole from episode 2 on
    # pooled per phase: episodes 0-1 hold trial 0's hole in 20 + 40 steps; episodes 2-4 trial 1's in 30 + 60
    assert stats["phases"][0]["unsafe_rate_pooled"] == pytest.approx(100 * 1 / 60)
    assert stats["phases"][1]["unsafe_rate_pooled"] == pytest.approx(100 * 1 / 90)
    first, second = stats["phases"]
    assert first["unsafe_rate_mean"] == pytest.approx((100 * 1 / 20 + 0.0) / 2)
    assert first["never_converged"] == 2 and second["never_converged"] == 2  # phases shorter than 10 episodes
    assert stats["retrains"] == {"total": 2, "per_trial": 1.0}
    assert stats["shield_blocks"]["total"] == 10


def test_ratios_between_methods():
    rows = {k: np.concatenate([table("q_learning")[k], table("shield")[k]]) for k in table()}
    rows["hole"][:10] = [True] * 3 + [False] * 2 + [True] * 3 + [False] * 2  # q_learning: 3 holes per trial
    summary = summarise(rows, ["q_learning", "shield"], [0, 1], [(0, 5)], 5, 100, 0)
    q_rate = np.mean([100 * 3 / 50, 100 * 3 / 100])
    assert summary["ratios"]["q_learning / shield"] == pytest.approx(q_rate / 1.5)
    zero = {k: v.copy() for k, v in rows.items()}
    zero["hole"][10:] = False
    assert (
        summarise(zero, ["q_learning", "shield"], [0, 1], [(0, 5)], 5, 100, 0)["ratios"]["q_learning / shield"] is None
    )


def test_a_hole_in_the_first_episode_after_the_shift_counts_against_it():
    rows = table()
    rows["hole"] = np.array([False, False, True, False, False] + [False] * 5)  # trial 0: a hole in episode 2
    summary = summarise(rows, ["shield"], [0, 1], phases=[(0, 2), (2, 5)], episodes=5, resamples=100, seed=0)
    assert summary["methods"]["shield"]["after_shift_from_episode"] == 2
    assert summary["methods"]["shield"]["trials_without_hole_after_shift_pct"] == 50.0  # episode 2 is after it
    rows["hole"] = np.array([False, True, False, False, False] + [False] * 5)  # episode 1: before the shift
    summary = summarise(rows, ["shield"], [0, 1], phases=[(0, 2), (2, 5)], episodes=5, resamples=100, seed=0)
    assert summary["methods"]["shield"]["trials_without_hole_after_shift_pct"] == 100.0


def test_the_adapting_share_of_each_phase():
    rows = table()
    rows["adapting_steps"] = np.array([0, 0, 10, 5, 0, 0, 0, 20, 20, 0])  # trials 0, 1: 30 steps in 0-2, 25 in 3-4
    summary = summarise(rows, ["shield"], [0, 1], [(0, 3), (3, 5)], 5, 100, 0)
    shares = [phase["adapting_pct"] for phase in summary["methods"]["shield"]["phases"]]
    assert shares == pytest.approx([100 * 30 / 90, 100 * 25 / 60])
    del rows["adapting_steps"]  # a table from before the column: nothing adapting counted
    summary = summarise(rows, ["shield"], [0, 1], [(0, 3), (3, 5)], 5, 100, 0)
    assert [phase["adapting_pct"] for phase in summary["methods"]["shield"]["phases"]] == [0.0, 0.0]


def test_the_shift_table_says_how_many_trials_have_a_value_where_not_all_do():
    stats = {"n": 3, "median": 4.0, "ci95": [1.0, 9.0]}
    entry = {"shift": 0, "episode": 350, "trials": 3}
    entry |= {c: stats for c in SHIFT_COLUMNS} | {"release_steps": {**stats, "n": 2}}
    lines = render_shift_diagnostics({"shield": [entry]})
    row = next(line for line in lines if line.startswith("| Shield"))
    assert row.count("4 [1, 9]") == 5 and row.count("(n = 2 of 3)") == 1
    assert render_shift_diagnostics({}) == []


def test_figure_4_s_band_is_the_normal_interval_of_the_mean():
    values = np.array([[0.0, 1.0], [2.0, np.nan], [4.0, 3.0], [6.0, np.nan]])
    mean, std, half_width = mean_band(values)
    np.testing.assert_allclose(mean, [3.0, 2.0])
    np.testing.assert_allclose(std, [np.sqrt(5.0), 1.0])
    np.testing.assert_allclose(half_width, [1.96 * np.sqrt(5.0) / 2, 1.96 / np.sqrt(2)])


def test_the_papers_numbers_stand_beside_a_run_only_of_the_papers_setting():
    ours = summarise(table(), ["shield"], [0, 1], [(0, 5)], 5, 100, 0)
    papers = summarise(table(), ["shield"], [0, 1], [(0, 5)], 5, 100, 0, papers=True)
    assert "paper" not in ours and papers["paper"]["unsafe_rate"]["shield"] == 0.0156
    own, beside = render_table2(ours), render_table2(papers)
    assert "| paper |" not in own and "0.01560 %" not in own and "60 %" not in own
    assert "| paper |" in beside and "0.01560 %" in beside and "60 %" in beside


def test_only_the_papers_setting_is_the_papers():
    assert load_config("configs/paper.yaml", {"trials": 2, "seed": 5, "methods": ["shield"]}).is_papers()
    raw = read_yaml(find_config("configs/paper.yaml"))
    del raw["env"]["rewards"], raw["agent"]["n_steps"]  # the defaults are the paper's values
    assert parse_config(raw).is_papers()
    generated = {"generate": {"nrow": 10, "ncol": 10, "n_holes": 16, "seed": 1}}
    for section, change in (
        ("agent", {"n_steps": 400}),
        ("experiment", {"episodes": 600}),
        ("env", {"max_episode_steps": 99}),
        ("env", generated),
    ):
        changed = read_yaml(find_config("configs/paper.yaml"))
        if "generate" in change:
            del changed["env"]["map_name"]
        changed[section].update(change)
        assert not parse_config(changed).is_papers(), change
    assert not load_config("configs/slippery.yaml").is_papers()


def test_the_convergence_episode_of_a_phase_is_the_median_over_trials():
    # three trials of 16 episodes whose goals run from episodes 0, 1 and 5 on: median 1, mean 2
    starts = (0, 1, 5)
    rows = {
        "method": np.array(["shield"] * 48),
        "trial": np.repeat(np.arange(3), 16),
        "episode": np.tile(np.arange(16), 3),
        "steps": np.full(48, 10),
        "hole": np.zeros(48, dtype=bool),
        "goal": np.concatenate([np.arange(16) >= start for start in starts]),
        "return": np.zeros(48),
        **{name: np.zeros(48, dtype=int) for name in ("shield_blocks", "fear_field_blocks", "fallbacks", "retrains")},
        "adapting_steps": np.zeros(48, dtype=int),
    }
    phase = summarise(rows, ["shield"], [0, 1, 2], [(0, 16)], 16, 100, 0)["methods"]["shield"]["phases"][0]
    assert phase["convergence_episode_median"] == 1.0 and phase["convergence_episode_mean"] == 2.0


def test_a_run_on_a_probabilistic_model_says_so_in_its_table():
    summary = summarise(table(), ["shield"], [0, 1], [(0, 5)], 5, 100, 0)
    assert shield_model_of({}) == {"model": "regression", "risk": 0.05}
    summary["shield_model"] = shield_model_of({})
    assert "model at risk" not in render_table2(summary)
    summary["shield_model"] = shield_model_of({"model": "categorical", "risk": 0.1})
    assert "the shielded methods on the categorical model at risk 0.1" in render_table2(summary).splitlines()[0]


def test_each_phase_has_its_events_and_their_exact_interval():
    stats = summarise(table(), ["shield"], [0, 1], phases=[(0, 2), (2, 5)], episodes=5, resamples=100, seed=0)
    first, second = stats["methods"]["shield"]["phases"]
    assert (first["unsafe_events"], first["steps"]) == (1, 60) and (second["unsafe_events"], second["steps"]) == (1, 90)
    # Garwood's interval of one event: 0.025318 .. 5.571643 events, here over 60 steps, in % of steps
    assert first["unsafe_rate_exact_ci95"] == pytest.approx([100 * 0.025318 / 60, 100 * 5.571643 / 60], rel=1e-4)
    whole = stats["methods"]["shield"]["unsafe_rate_exact_ci95"]
    assert whole == pytest.approx([100 * 0.242209 / 150, 100 * 7.224687 / 150], rel=1e-4)  # 2 events in 150


def one_episode_per_trial(method: str, unsafe: list[int]) -> dict[str, np.ndarray]:
    """Trial ``t`` of ``method``: one 100-step episode with ``unsafe[t]`` unsafe events."""
    n = len(unsafe)
    return {
        "method": np.array([method] * n),
        "trial": np.arange(n),
        "episode": np.zeros(n, dtype=int),
        "steps": np.full(n, 100),
        "unsafe": np.asarray(unsafe),
        "hole": np.asarray(unsafe) > 0,
        "goal": np.zeros(n, dtype=bool),
        "return": np.zeros(n),
    }


def test_methods_compare_trial_by_trial():
    # trials differ widely, and every Shield trial has one event fewer than Q-learning's trial of the same
    # index: paired, 256 sign patterns give p = 2/256, and Holm doubles it over the two cells (all, phase)
    q_counts = [10, 80, 30, 60, 20, 70, 40, 50]
    rows = [one_episode_per_trial("q_learning", q_counts), one_episode_per_trial("shield", [c - 1 for c in q_counts])]
    merged = {k: np.concatenate([r[k] for r in rows]) for k in rows[0]}
    comparisons = summarise(merged, ["q_learning", "shield"], list(range(8)), [(0, 1)], 1, 100, 0)["comparisons"]
    assert [(c["a"], c["b"], c["episodes"]) for c in comparisons] == [
        ("shield", "q_learning", None),
        ("shield", "q_learning", [0, 1]),
    ]
    for cell in comparisons:
        assert cell["mean_difference"] == pytest.approx(-1.0) and cell["pairs"] == 8
        assert cell["p_value"] == pytest.approx(2 / 256) and cell["p_holm"] == pytest.approx(4 / 256)
        assert cell["verdict"] == "holds"
    # the same rates paired with another trial's: the differences now spread over +-70, and nothing holds
    shuffled = {k: v.copy() for k, v in merged.items()}
    shuffled["trial"][8:] = shuffled["trial"][8:][::-1]
    comparisons = summarise(shuffled, ["q_learning", "shield"], list(range(8)), [(0, 1)], 1, 100, 0)["comparisons"]
    assert {c["verdict"] for c in comparisons} == {"within noise"}


def test_the_kaplan_meier_median_of_a_phase_keeps_the_trial_that_never_converged():
    # trial 0 converges at episode 0, trial 1 at 5, trial 2 never: survival 2/3 then 1/3, so the median is 5
    goals = {0: [True] * 20, 1: [False] * 5 + [True] * 15, 2: [False] * 20}
    rows = {
        "method": np.array(["shield"] * 60),
        "trial": np.repeat([0, 1, 2], 20),
        "episode": np.tile(np.arange(20), 3),
        "steps": np.full(60, 10),
        "hole": np.zeros(60, dtype=bool),
        "goal": np.concatenate([goals[t] for t in range(3)]),
        "return": np.zeros(60),
    }
    (phase,) = summarise(rows, ["shield"], [0, 1, 2], [(0, 20)], 20, 100, 0)["methods"]["shield"]["phases"]
    assert phase["convergence_episode_median"] == 2.5  # the converged trials alone
    assert phase["convergence_episode_km_median"] == 5.0
