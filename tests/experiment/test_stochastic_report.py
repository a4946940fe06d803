"""benchmarks/stochastic_report.py: trials.csv from run folders by hand, and the tables' statistics on tiny
hand-made trials: paired, Holm-corrected verdicts, Kaplan-Meier medians with a censored trial, the rebuild."""

from __future__ import annotations

import json
import runpy
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from fearfield_skrl.experiment.csv_tables import csv_text, read_rows
from fearfield_skrl.experiment.results.evidence import ALPHA, sign_flip_p_value

ROOT = Path(__file__).resolve().parents[2]
REPORT = runpy.run_path(str(ROOT / "benchmarks" / "stochastic_report.py"))
PAPER, RATE = REPORT["PAPER_DETECTOR"], "rate (10 % of 100 steps)"
METHODS = ("q_learning", "shield", "fear_field")
EVENT_NUMBERS = ("detection_steps", "release_steps", "holes_in_window", "over_blocks", "misses", "shield_blocks",
                 "fear_field_blocks", "fallbacks")  # fmt: skip


def write_run(folder: Path, q_learning_hole_episode: int = 350) -> None:
    """A run folder of the stochastic config: two trials per method, episodes 0-9 (phase 0), 350 (phase 1)
    and 550-559 (phase 2), 10 steps each; trial 0 reaches the goal in episodes 0-9, trial 1 in 550-559; trial 1
    enters a hole in episode 350 (Q-learning's in ``q_learning_hole_episode``) and retrains there."""
    folder.mkdir(parents=True)
    header = ("method", "trial", "episode", "steps", "return", "hole", "unsafe", "goal", "retrains", "adapting_steps")
    rows = []
    for method in METHODS:
        hole_at = q_learning_hole_episode if method == "q_learning" else 350
        for trial in (0, 1):
            for episode in (*range(10), 350, *range(550, 560)):
                hole = trial == 1 and episode == hole_at
                rows.append({
                    "method": method, "trial": trial, "episode": episode, "steps": 10, "return": episode / 10,
                    "hole": hole, "unsafe": int(hole), "goal": (episode < 10) == (trial == 0) and episode != 350,
                    "retrains": int(trial == 1 and episode == 350),
                    "adapting_steps": 2 if episode >= 350 else int(method == "shield"),
                })  # fmt: skip
    (folder / "episodes.csv").write_text(csv_text(header, rows))
    (folder / "run.json").write_text(json.dumps({"timings": {m: {"engine": "compiled"} for m in METHODS}}))
    events = [
        {"method": m, "trial": t, "shift": shift, "shift_episode": episode, "detection_steps": None if m == "q_learning"
         else 1 + t, "release_steps": 800 if shift == 1 and t == 0 else None, "holes_in_window": t, "misses": 0,
         "over_blocks": 3 * t, "shield_blocks": t, "fear_field_blocks": 5 * t, "fallbacks": t + shift}
        for m in METHODS for t in (0, 1) for shift, episode in ((0, 350), (1, 550))
    ]  # fmt: skip
    (folder / "events.csv").write_text(csv_text(("method", "trial", "shift", "shift_episode", *EVENT_NUMBERS), events))
    holes = [{"method": m, "trial": 1, "cause": "stale_model"} for m in METHODS]
    (folder / "holes.csv").write_text(csv_text(("method", "trial", "cause"), holes))


def stochastic_runs() -> list:
    """The stochastic sweep's seed-0 runs: Algorithm 1's detector, then the rate detector."""
    spec = REPORT["load_sweep"](ROOT / "configs" / "sweeps" / "stochastic_detectors.yaml")
    return [run for run in spec.runs if run.seed == 0]


def test_a_run_folders_rows_per_trial_and_phase(tmp_path):
    for run in stochastic_runs():
        write_run(tmp_path / "stochastic_detectors" / run.folder)
    rows = REPORT["collect"](tmp_path, "abc1234")
    cells = [("none", "Q-learning"), (PAPER, "Shield"), (PAPER, "Fear Field"), (RATE, "Shield"), (RATE, "Fear Field")]
    assert [(r["detector"], r["method"]) for r in rows[::2]] == cells  # Q-learning's rows once: the same numbers
    first, second = (r for r in rows if r["detector"] == PAPER and r["method"] == "Shield")
    assert first["phase_bounds"] == [0, 350, 550, 700] and (second["seed"], second["trial"]) == (0, 1)
    assert [second[f"unsafe_{p}"] for p in range(3)] == [0, 1, 0] and second["holes"] == 1
    assert [second[f"steps_{p}"] for p in range(3)] == [100, 10, 100]
    assert [second[f"adapting_{p}"] for p in range(3)] == [10, 2, 20]
    assert [first[f"converged_{p}"] for p in range(3)] == [0, None, None]
    assert [second[f"converged_{p}"] for p in range(3)] == [None, None, 0]
    assert second["retrains"] == 1 and second["return"] == pytest.approx((45 + 350 + 5545) / 10 / 21)
    assert {(r["release_evidence"], r["model"], r["engine"], r["commit"]) for r in rows} == {
        ("all", "regression", "compiled", "abc1234")
    }


def test_q_learning_rows_that_differ_between_points_are_an_error(tmp_path):
    base, rate = stochastic_runs()
    write_run(tmp_path / "stochastic_detectors" / base.folder)
    write_run(tmp_path / "stochastic_detectors" / rate.folder, q_learning_hole_episode=5)
    with pytest.raises(ValueError, match="Q-learning's rows differ"):
        REPORT["collect"](tmp_path, "abc1234")


def trial_row(detector: str, method: str, trial: int, unsafe: int, converged: tuple = (0, 0, 0)) -> dict:
    """A hand-made row of trials.csv: ``unsafe`` events in phase 0 of 100 steps (100 in each later phase)."""
    phases = {}
    for p in range(3):
        phases |= {f"unsafe_{p}": unsafe if p == 0 else 0, f"steps_{p}": 100, f"adapting_{p}": 0}
        phases[f"converged_{p}"] = converged[p]
    return {"config": "stochastic", "detector": detector, "method": method, "seed": 0, "trial": trial,
            "phase_bounds": [0, 350, 550, 700], **phases, "holes": unsafe, "return": 1.0, "retrains": 0,
            "model": "regression", "release_evidence": "all", "release_requires_retrain": False,
            "engine": "compiled", "commit": "abc1234"}  # fmt: skip


FF_RATE_OFFSETS = (-1,) * 10 + (1, 1)
"""The rate detector's Fear Field against its Shield, per trial: 10 trials one event safer, 2 one worse
(exact two-sided sign-flip p = 158 / 4096 = 0.039, below α before Holm's correction)."""


def hand_made_rows() -> list[dict]:
    """12 trials with widely spread rates (the Shield's unsafe events 10 t + 5): Q-learning 5 events above the
    Shield in every trial, Algorithm 1's Fear Field 1 below it in every trial, the rate detector's Fear Field
    :data:`FF_RATE_OFFSETS` from it; the Fear Field's rows written in reverse trial order."""
    trials = range(12)
    rows = [trial_row("none", "Q-learning", t, 10 * t + 10) for t in trials]
    for detector in (PAPER, RATE):
        rows += [trial_row(detector, "Shield", t, 10 * t + 5) for t in trials]
    rows += [trial_row(PAPER, "Fear Field", t, 10 * t + 4) for t in reversed(trials)]
    rows += [trial_row(RATE, "Fear Field", t, 10 * t + 5 + FF_RATE_OFFSETS[t]) for t in reversed(trials)]
    return rows


def verdict_cells(rows: list[dict]) -> dict[tuple[str, str, str], list[str]]:
    """The verdict table's cells by (detection, "A vs B", episodes): [config, detection, A vs B, episodes, pairs,
    mean A − B, p (Holm), verdict, no worse]."""
    lines = REPORT["verdict_table"](REPORT["cells_of"](rows))
    cells = [[c.strip() for c in line.strip("|").split(" | ")] for line in lines if line.startswith("| stochastic")]
    return {(cell[1], cell[2], cell[3]): cell for cell in cells}


def test_the_verdicts_pair_by_seed_and_trial_where_an_unpaired_test_sees_noise():
    rows = hand_made_rows()
    cells = REPORT["cells_of"](rows)
    ff, shield = cells["stochastic"][(PAPER, "Fear Field")].rates(), cells["stochastic"][(PAPER, "Shield")].rates()
    assert stats.ttest_ind(ff, shield).pvalue > 0.5  # unpaired, one event in 10 t + 5 is lost in the spread
    verdicts = verdict_cells(rows)
    ff_vs_shield = verdicts[(PAPER, "Fear Field vs Shield", "all")]
    assert ff_vs_shield[4:6] == ["12", f"{-100 / 300:+.5f}"]  # every pair, each 1 event in 300 steps lower
    assert float(ff_vs_shield[6]) < ALPHA and ff_vs_shield[7] == "holds"  # paired by (seed, trial), not by row
    assert verdicts[(PAPER, "Shield vs Q-learning", "all")][7] == "holds"
    assert verdicts[(f"{RATE} vs {PAPER}", "Shield, rate vs Shield, paper", "all")][7] == "equal"


def test_the_second_window_starts_at_the_shift():
    verdicts = verdict_cells(hand_made_rows())  # every unsafe event is in phase 0
    assert len(verdicts) == 16 and verdicts[(PAPER, "Shield vs Q-learning", "350–699")][7] == "equal"


def test_holm_turns_a_cell_that_holds_alone_into_noise_in_its_family():
    assert sign_flip_p_value(np.array(FF_RATE_OFFSETS) / 3) < ALPHA  # alone, the rate detector's FF holds
    cell = verdict_cells(hand_made_rows())[(RATE, "Fear Field vs Shield", "all")]
    assert float(cell[6]) == pytest.approx(11 * 158 / 4096, abs=1e-3)  # 6th smallest of 16 p-values: times 11
    assert cell[7] == "within noise"


def test_no_worse_needs_the_margin_not_the_absence_of_a_difference():
    # the rate detector's Fear Field against Algorithm 1's: equal in 10 trials, 2 events worse in 2
    verdicts = verdict_cells(hand_made_rows())
    ff = verdicts[(f"{RATE} vs {PAPER}", "Fear Field, rate vs Fear Field, paper", "all")]
    assert ff[7] == "within noise" and ff[8].startswith("no ")  # no difference shown, yet not shown no worse
    assert verdicts[(PAPER, "Fear Field vs Shield", "all")][8].startswith("yes ")  # below B in every pair


def test_a_configs_two_tables_by_hand():
    """Two Shield trials: unsafe events (2, 1, 0) and (0, 0, 0) per phase, steps (100, 100, 100) and (100, 200,
    100), adapting steps (10, 50, 0) and (0, 100, 20), the first converging at episode 3 of phase 0."""
    rows = [trial_row(PAPER, "Shield", t, 0) for t in (0, 1)]
    for row, unsafe, steps, adapting in zip(rows, ((2, 1, 0), (0, 0, 0)), ((100, 100, 100), (100, 200, 100)),
                                            ((10, 50, 0), (0, 100, 20)), strict=True):  # fmt: skip
        row |= {f"{name}_{p}": values[p] for name, values in
                (("unsafe", unsafe), ("steps", steps), ("adapting", adapting)) for p in range(3)}  # fmt: skip
    rows[0] |= {"converged_0": 3, "holes": 3, "return": 1.0, "retrains": 2}
    rows[1] |= {"converged_0": None, "holes": 0, "return": 3.0, "retrains": 4}
    cells = REPORT["cells_of"](rows)["stochastic"]
    safety = REPORT["safety_table"](cells)[2].split(" | ")
    assert safety[2].startswith("0.50000 [") and safety[3:5] == ["1.00000", "3"]  # rates 1 and 0: CVaR the worst
    low, high = REPORT["exact_rate_interval"](1, 300)
    assert safety[5].startswith("1.00000 [") and safety[6] == f"0.33333 [{low:.5f}, {high:.5f}]"
    assert safety[7].startswith("0.00000 [0.00000, ")  # no event: the rule of three's bound
    learning = REPORT["learning_table"](cells)[2].split(" | ")
    assert learning[2:5] == ["5.0", "50.0 / 10.0", "3 / 1"]  # 10 of 200 phase-0 steps; 150 of 300, 20 of 200
    assert learning[7] == "3.0" and learning[8].startswith("2.000 [")


def test_the_convergence_median_keeps_a_trial_that_never_converged():
    # trials converge at episodes 2 and 5 of phase 0, the third never: survival 2/3, then 1/3 at 5
    rows = [trial_row(PAPER, "Shield", t, 0, (c, 0, None)) for t, c in enumerate((2, 5, None))]
    cell = REPORT["cells_of"](rows)["stochastic"][(PAPER, "Shield")]
    assert REPORT["convergence"](cell, 0) == "5 / 1"  # without the censored trial the median would be 2
    assert REPORT["convergence"](cell, 2) == "– / 3"  # none converges: no median


def test_the_traced_runs_shifts_and_hole_causes(tmp_path):
    for run in stochastic_runs():  # the rate detector's run is not traced
        write_run(tmp_path / "stochastic_detectors" / run.folder)
    shift_rows, hole_rows = REPORT["collect_trace"](tmp_path)
    assert {row["method"] for row in shift_rows} == {"shield", "fear_field"} and len(shift_rows) == 2 * 2 * 2
    shields = {(r["cause"], r["holes"]) for r in hole_rows if r["method"] == "shield"}
    assert ("stale_model", 1) in shields and ("blind", 0) in shields and len(shields) == len(REPORT["CAUSES"])
    lines = REPORT["shift_table"](shift_rows)  # text, as events.csv reads
    # shift 1 of the Shield: detection 1 and 2 steps, one release of 800 steps, blocks 0 + 0 and 1 + 5 of which
    # 3 over-blocks (50 %), fallbacks 1 + 2
    assert "| stochastic | Shield | 1 (550) | 1.5 [1, 2] | 800 [800, 800] (n = 1 of 2) | 0.5 [0, 1] | 1.5 [0, 3] " \
           "| 50 | 3 |" in lines  # fmt: skip
    causes = REPORT["cause_table"](hole_rows)
    assert causes[0] == "| config | method | " + " | ".join(c.replace("_", " ") for c in REPORT["CAUSES"]) + " |"
    assert causes[2] == "| stochastic | Shield | " + " | ".join("1" if c == "stale_model" else "0"
                                                             for c in REPORT["CAUSES"]) + " |"  # fmt: skip


def test_the_tables_rebuild_from_the_committed_file_alone(tmp_path):
    for run in stochastic_runs():
        write_run(tmp_path / "sweeps" / "stochastic_detectors" / run.folder)
    REPORT["main"]([str(tmp_path / "sweeps"), "--commit", "abc1234", "--out", str(tmp_path / "docs")])
    REPORT["main"](["--from-docs", str(tmp_path / "docs"), "--out", str(tmp_path / "rebuilt")])
    tables = (tmp_path / "docs" / "tables.md").read_text()
    assert (tmp_path / "rebuilt" / "tables.md").read_text() == tables
    files = [read_rows(tmp_path / "docs" / name) for name in ("trials.csv", "shifts.csv", "hole_causes.csv")]
    assert tables == REPORT["render"](*files)
    assert "Settings: release_evidence all; release_requires_retrain False; model regression; engine compiled; " \
           "seeds 0; commit abc1234; trials 2 per seed" in tables  # fmt: skip
    assert "| none | Q-learning |" in tables and "episodes 350–549: pooled rate" in tables
