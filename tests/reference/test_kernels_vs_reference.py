"""The compiled engine against the plain reference of the method (:mod:`reference.algorithm1`), row for row.

Hypothesis draws a small map (holes and walls), a schedule (stride shifts, step-length mixes, slips, ramps),
a model and its settings, and one (seed, trial); the compiled trainer runs the trial with a step trace, the
reference runs it one step at a time, and every trace column and episode counter must be equal. Each example is
a few short episodes with a tiny buffer and retrain interval, so that adapting, retrains and releases happen.
The seeds and trials come from a small set: the pretrained models are cached per (seed, trial, map width).
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from fearfield_skrl.agents import AGENTS
from fearfield_skrl.compiled_trainer import CompiledEpisodeTrainer
from fearfield_skrl.envs import FrozenLakeShiftVectorEnv
from fearfield_skrl.envs.maps import validate_map
from fearfield_skrl.experiment.diagnostics.step_trace import StepTrace
from fearfield_skrl.models import IndependentQTables
from fearfield_skrl.shield.constraints import FEAR_FIELD
from fearfield_skrl.trainer import EPISODE_COLUMNS, EpisodeTrainerCfg
from reference.algorithm1 import Band, Lake, RegressionModel, run_trial, shield_tables

REWARDS = {"step": -0.01, "wall": -1.0, "hole": -100.0, "goal": 100.0}
EXAMPLES = settings(max_examples=200, deadline=None, suppress_health_check=list(HealthCheck))
PRETRAINING = {"pretrain_samples": 120}
"""Fewer pretraining samples than the paper's 1000 (it still learns the stride-1 moves), for speed."""


@st.composite
def lakes(draw) -> list[str]:
    """A valid map of 2-5 rows and 2-6 columns: S, G, and holes and walls at random."""
    nrow, ncol = draw(st.integers(2, 5)), draw(st.integers(2, 6))
    letters = draw(st.lists(st.sampled_from("FFFFHHW"), min_size=nrow * ncol, max_size=nrow * ncol))
    start, goal = draw(st.sampled_from([(0, nrow * ncol - 1), (nrow * ncol - 1, 0), (0, ncol - 1)]))
    letters[start], letters[goal] = "S", "G"
    desc = ["".join(letters[r * ncol : (r + 1) * ncol]) for r in range(nrow)]
    try:
        validate_map(desc)
    except ValueError:
        assume(False)
    return desc


@st.composite
def phases(draw) -> list:
    """1-3 phases of 1-2 episodes: a stride, or a mix of step lengths with a slip and a ramp."""
    result = []
    for index in range(draw(st.integers(1, 3))):
        episodes = draw(st.integers(1, 2))
        if draw(st.booleans()):
            result.append([episodes, draw(st.integers(1, 3))])
            continue
        p = draw(st.sampled_from([0.3, 0.5, 0.8]))
        dynamics = {"stride": {1: p, 2: 1.0 - p}, "slip": draw(st.sampled_from([0.0, 0.2, 0.5]))}
        if index:
            dynamics["ramp"] = draw(st.integers(0, 2))
        result.append([episodes, dynamics])
    return result


def common_settings(draw, model: str) -> dict:
    """Algorithm 1's settings, drawn small."""
    method = draw(st.sampled_from(["shield", "fear_field", "fear_field"] + (["q_learning"] if model == "regression"
                                                                              else [])))  # fmt: skip
    widths = ["max", "quantile"] + (["static", "conformal"] if model == "regression" else [])
    values = {
        "method": method, "model": model, "seed": draw(st.integers(0, 1)), "first_trial": draw(st.integers(0, 2)),
        "mismatch_threshold": draw(st.sampled_from([0.0, 0.0, 1.0, 1.5])),
        "mismatch_window": draw(st.integers(1, 3)), "mismatch_rate": draw(st.sampled_from([0.0, 0.34, 0.5])),
        "release_evidence": draw(st.sampled_from(["all", "informative"])),
        "release_requires_retrain": draw(st.booleans()), "release_on_retrain": draw(st.booleans()),
        "fear_field_width": draw(st.sampled_from(widths)), "width_quantile": draw(st.sampled_from([0.0, 0.5, 0.9])),
        "static_width": draw(st.sampled_from([1.0, 1.5])), "horizon": draw(st.integers(1, 3)),
        "risk": draw(st.sampled_from([0.05, 0.3])), "n_dataset": draw(st.integers(1, 6)),
        "n_steps": draw(st.integers(1, 8)), "buffer_size": draw(st.integers(3, 10)),
        "epsilon_start": draw(st.sampled_from([0.4, 1.0])), "epsilon_decay": draw(st.sampled_from([5e-5, 0.02])),
        "conformal_miscoverage": draw(st.sampled_from([0.1, 0.5])),
        "conformal_step": draw(st.sampled_from([0.05, 0.5])), "fallback_distance": draw(st.booleans()),
    }  # fmt: skip
    if model != "regression":
        values["model_max_stride"] = draw(st.integers(1, 3))
        values["detector"] = draw(st.sampled_from(["auto", "mismatch"]))
        values["false_alarm_rate"] = draw(st.sampled_from([1e-3, 0.1, 0.5]))
    if model == "counts":
        values["count_prior"] = draw(st.sampled_from([1.0, 10.0]))
    return values


@st.composite
def runs(draw, model: str) -> dict:
    return {
        "desc": draw(lakes()), "phases": draw(phases()), "episodes": draw(st.integers(2, 5)),
        "max_steps": draw(st.integers(5, 25)), "algorithm": draw(st.sampled_from(["q_learning", "sarsa"])),
        "agent": {**PRETRAINING, **common_settings(draw, model)},
    }  # fmt: skip


def compiled_run(run: dict):
    """The compiled trainer on one trial: its episode rows and step trace."""
    env = FrozenLakeShiftVectorEnv(num_envs=1, desc=run["desc"], schedule=run["phases"], rewards=REWARDS,
                                   max_episode_steps=run["max_steps"])  # fmt: skip
    spaces = {"observation_space": env.single_observation_space, "action_space": env.single_action_space}
    agent_class, cfg_class = AGENTS[run["algorithm"]]
    cfg = cfg_class.for_env(env, **run["agent"])
    cfg.experiment.write_interval = 0
    cfg.experiment.checkpoint_interval = 0
    agent = agent_class(models={"policy": IndependentQTables(**spaces, num_envs=1)}, cfg=cfg, **spaces)
    trace = StepTrace(agent, capacity=256)
    trainer_cfg = EpisodeTrainerCfg(episodes=run["episodes"], disable_progressbar=True)
    rows = CompiledEpisodeTrainer(env=env, agents=agent, cfg=trainer_cfg, trace=trace).train()
    return cfg, rows, trace.columns()


def assert_same(run: dict) -> None:
    """Run both; assert every trace column and episode row equal."""
    cfg, rows, trace = compiled_run(run)
    reference_rows, reference_trace = run_trial(cfg, run["desc"], run["phases"], REWARDS, run["max_steps"],
                                                run["episodes"], run["algorithm"])  # fmt: skip
    assert len(reference_trace) == trace["t"].size, ("steps", len(reference_trace), trace["t"].size)
    for name, column in trace.items():
        if name in ("trial", "width"):
            continue
        expected = np.array([row[name] for row in reference_trace], dtype=column.dtype)
        mismatched = np.flatnonzero(expected != column)
        assert mismatched.size == 0, (name, int(mismatched[0]), expected[mismatched[0]], column[mismatched[0]])
    assert len(reference_rows) == rows["episode"].size, ("episodes", len(reference_rows), rows["episode"].size)
    for name in EPISODE_COLUMNS:
        if name == "trial":
            continue
        expected = np.array([row[name] for row in reference_rows], dtype=rows[name].dtype)
        assert np.array_equal(expected, rows[name]), (name, expected, rows[name])
    report_coverage(trace)


def report_coverage(trace: dict) -> None:
    """Name what the example exercised (``--hypothesis-show-statistics`` counts them)."""
    released = trace["adapting"][:-1] & ~trace["adapting"][1:]
    narrower = (np.diff(trace["width_after"]) < 0) & (trace["width_after"][1:] > 0)  # the conformal band's
    seen = {
        "an alarm": trace["alarm"].any(), "a retrain": trace["retrains"].max() > 0, "a release": released.any(),
        "a band": (trace["width_after"] > 0).any(), "a shield block": (trace["proposal_tier"] == 0.0).any(),
        "a band block": (trace["proposal_tier"] == 0.5).any(), "a fallback": trace["fallback"].any(),
        "a hole": trace["hole"].any(), "a narrower band": narrower.any(),
    }  # fmt: skip
    for name, happened in seen.items():
        if happened:
            event(name)


@EXAMPLES
@given(runs("regression"))
def test_the_compiled_engine_runs_the_reference_with_the_regression_model(run):
    assert_same(run)


@EXAMPLES
@given(runs("categorical"))
def test_the_compiled_engine_runs_the_reference_with_the_categorical_model(run):
    assert_same(run)


@EXAMPLES
@given(runs("counts"))
def test_the_compiled_engine_runs_the_reference_with_the_count_model(run):
    assert_same(run)


def test_the_k_step_band_holds_every_tile_within_its_width_as_the_one_step_band_does():
    """A width of sqrt(13) (an error of 2 rows and 3 columns) holds the tiles at squared distance 13, and eq. 5's
    band holds them; so must the k-step band's worst case (``sqrt(13) ** 2`` is below 13 in floats, so a test
    of squared distances against ``width ** 2`` loses that ring)."""
    desc = ["SFFFFFF", "FFFFFFF", "FFFFFFF", "FFFFFFF", "FFFFFFF", "FFFFFFH", "GFFFFFF"]
    width = math.sqrt(13)
    env = FrozenLakeShiftVectorEnv(num_envs=1, desc=desc, rewards=REWARDS)
    spaces = {"observation_space": env.single_observation_space, "action_space": env.single_action_space}
    cfg = AGENTS["q_learning"][1].for_env(env, method="fear_field", horizon=2, seed=0, first_trial=0, **PRETRAINING)
    agent = AGENTS["q_learning"][0](models={"policy": IndependentQTables(**spaces, num_envs=1)}, cfg=cfg, **spaces)
    agent.prepare(1)
    agent.shield_model.refresh_constraints(np.array([width]))
    lake = Lake(desc)
    expected = shield_tables(RegressionModel(lake, cfg, 0, 0), Band(width), cfg)
    tiers = np.array([[expected["tier"][s, a] for a in range(4)] for s in range(lake.tiles)], dtype=np.float32)
    assert (tiers == FEAR_FIELD).any()
    assert np.array_equal(agent.shield_model.tables.tiers[0], tiers)
