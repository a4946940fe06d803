"""The sensitivity study's paired section (benchmarks/sensitivity_report.py): every point against Table 1, per
method and score, paired by (seed, trial) and Holm-corrected; and the per-trial rows it reads from a sweep."""

from __future__ import annotations

import runpy
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
REPORT = runpy.run_path(str(ROOT / "benchmarks" / "sensitivity_report.py"))


def trial(point: str, seed: int, trial_index: int, unsafe: int, unsafe_after: int = 0) -> dict:
    """One trials.csv row as read back (strings): 1000 steps, 500 of them from the shift on."""
    return {
        "point": point, "method": "fear_field", "seed": str(seed), "trial": str(trial_index), "steps": "1000",
        "unsafe": str(unsafe), "steps_after_shift": "500", "unsafe_after_shift": str(unsafe_after), "commit": "abc",
    }  # fmt: skip


def verdicts(lines: list[str]) -> dict[tuple[str, str], tuple[str, str, str]]:
    """(score, point) -> (mean difference, p Holm, verdict) of :func:`paired_rows`'s table."""
    rows = [line.strip("|").split(" | ") for line in lines[2:]]
    return {(r[0].strip(), r[2]): (r[4], r[5], r[6].strip()) for r in rows}


def test_each_point_is_paired_with_table_1_by_seed_and_trial_and_holm_corrected():
    # the seeds differ by far more than the points do, so only a paired test can see a point one event lower
    keys = [(seed, t) for seed in (0, 1) for t in range(5)]
    base = [trial("Table 1", s, t, unsafe=100 * s + 3 * t + 1) for s, t in keys]
    lower = [trial("n_steps=100", s, t, unsafe=100 * s + 3 * t) for s, t in keys]  # one event fewer in each
    noise = [trial("epochs=25", s, t, unsafe=100 * s + 3 * t + 1 + (1 if t % 2 else -1)) for s, t in keys]
    table = verdicts(REPORT["paired_rows"](base + lower + noise, "Table 1"))
    # 10 pairs, all one sign: an exact p of 2 / 1024, times 2 points (Holm) for the smaller of the family's two
    assert table[("whole run", "n_steps=100")] == ("-0.10000", f"{2 * 2 / 1024:.3g}", "holds")
    assert table[("whole run", "epochs=25")][2] == "within noise"
    assert table[("from the shift on", "n_steps=100")][2] == "equal"  # no event after the shift anywhere
    shuffled = [dict(row, trial=str((int(row["trial"]) + 1) % 5)) for row in lower]  # paired with other trials
    assert (
        verdicts(REPORT["paired_rows"](base + shuffled + noise, "Table 1"))[("whole run", "n_steps=100")][2] != "holds"
    )


def test_a_point_is_tested_on_the_pairs_both_ran():
    base = [trial("Table 1", 0, t, unsafe=5) for t in range(4)]
    point = [trial("n_steps=100", 0, t, unsafe=4) for t in range(2, 6)]  # trials 2-5; Table 1 ran 0-3
    assert verdicts(REPORT["paired_rows"](base + point, "Table 1"))[("whole run", "n_steps=100")][0] == "-0.10000"
    lines = REPORT["paired_rows"](base + point, "Table 1")
    assert lines[2].split(" | ")[3] == "2"  # the pairs column: trials 2 and 3


def test_the_trials_of_a_sweep_split_at_the_shift(tmp_path):
    spec = REPORT["load_sweep"](REPORT["SWEEP_FILE"])
    run = next(r for r in spec.runs if not r.point.values)  # Table 1's first seed
    folder = tmp_path / run.folder
    folder.mkdir(parents=True)
    (folder / "run.json").write_text("{}")
    shift = run.config.phase_bounds[0][1]
    assert shift == 350
    episodes = ["method,trial,episode,steps,unsafe"]
    episodes += [f"shield,0,{e},10,{int(e in (shift - 1, shift, shift + 5))}" for e in range(shift - 2, shift + 7)]
    (folder / "episodes.csv").write_text("\n".join(episodes) + "\n")
    (row,) = REPORT["collect_trials"](tmp_path, "abc")
    assert row["point"] == "Table 1" and row["seed"] == run.seed and row["commit"] == "abc"
    assert (row["steps"], row["unsafe"]) == (90, 3)
    assert (row["steps_after_shift"], row["unsafe_after_shift"]) == (70, 2)  # the shift's own episode counts after


def test_the_trials_need_the_commit(tmp_path):
    with pytest.raises(SystemExit):
        REPORT["main"](["--trials-from", str(tmp_path), "--from-docs", str(tmp_path)])
