"""``fearfield-compile`` warms the kernels a config's run needs: every method, each probabilistic model, a shift."""

import io

from fearfield_skrl.agents.shield_cfg import PROBABILISTIC_MODELS
from fearfield_skrl.cli.compile import WARM_SCHEDULE, warm_configs, warm_up
from fearfield_skrl.envs.schedule import EpisodeSchedule
from fearfield_skrl.experiment.running.config import load_config


def test_the_warm_up_runs_every_method_and_each_probabilistic_model_through_a_shift():
    config = load_config("configs/paper.yaml")
    runs = warm_configs(config)
    assert [method for _, method in runs] == [*config.methods, "fear_field", "fear_field"]
    assert [tiny.agent.get("model", "regression") for tiny, _ in runs[-2:]] == list(PROBABILISTIC_MODELS)
    strides = EpisodeSchedule(WARM_SCHEDULE).stride(range(sum(n for n, _ in WARM_SCHEDULE)))
    assert set(strides.tolist()) == {1, 2}  # a shift: the detector, the retrain and the band run
    for tiny, _ in runs:
        assert tiny.trials == 2 and tiny.env["schedule"] == WARM_SCHEDULE
        assert tiny.env["desc"] == config.env["desc"]  # the run's own map


def test_the_warm_up_says_its_progress_and_counts_what_compiled():
    config = load_config("configs/paper.yaml")
    said = io.StringIO()
    warm_up(config, stream=said)  # compiles what this process has not compiled yet, or nothing
    lines = said.getvalue().splitlines()
    assert len(lines) == len(warm_configs(config)) and lines[-1].startswith("fearfield-skrl: compiling: 5 of 5")
    assert warm_up(config, stream=io.StringIO()) == 0  # all compiled now: a second warm-up compiles nothing
