"""The shift events of the probabilistic shield: the detection is the likelihood detector's alarm as the agent
raised it (the first adapting step after a shift), and a landing no move class explains is an alarm at once."""

from __future__ import annotations

import numpy as np
import pytest

from fearfield_skrl.experiment.running.config import find_config, parse_config, read_yaml
from fearfield_skrl.experiment.running.run import run_method

RAMP = [[30, 1], [60, {"stride": 2, "ramp": 20}]]
SLIP_ONSET = [[30, 1], [60, {"stride": 1, "slip": 0.05}]]


def shield_config(model: str, schedule: list, trials: int = 6, **agent: object):
    raw = read_yaml(find_config("configs/paper.yaml"))
    raw["env"]["schedule"] = schedule
    raw["experiment"].update(trials=trials, methods=["shield"])
    raw["agent"].update(model=model, **agent)
    return parse_config(raw)


def first_adapting_steps(trace: dict, shift_episode: int) -> dict[int, int | None]:
    """Per trial: the steps from its shift's first step up to and including its first adapting step (from the
    trace's ``adapting`` column alone), ``None`` where it never adapted in the phase."""
    out: dict[int, int | None] = {}
    for trial in np.unique(trace["trial"]):
        rows = np.flatnonzero(trace["trial"] == trial)
        after = rows[trace["episode"][rows] >= shift_episode]
        assert not trace["adapting"][after[0] - 1]  # not adapting when the shift came: its first is the alarm's
        adapting = np.flatnonzero(trace["adapting"][after])
        out[int(trial)] = int(adapting[0]) + 1 if adapting.size else None
    return out


@pytest.mark.parametrize("model", ["counts", "categorical"])
@pytest.mark.parametrize("schedule", [RAMP, SLIP_ONSET], ids=["ramp", "slip_onset"])
def test_the_detection_is_the_first_adapting_step(model, schedule):
    run = run_method(shield_config(model, schedule), "shield", progress=False)
    events = run.diagnostics.events
    expected = first_adapting_steps(run.trace, schedule[0][0])
    detections = dict(zip(events["trial"], events["detection_steps"], strict=True))
    assert detections == expected
    assert any(value is not None and value > 1 for value in expected.values())  # a delay the test can miss


def test_a_stride_3_shift_is_detected_within_10_steps_in_every_trial():
    """``model_max_stride`` 2 has no class for a 3-tile move: such a landing is an alarm at once."""
    config = shield_config("counts", [[30, 1], [30, 3]])
    run = run_method(config, "shield", progress=False)
    adapting = first_adapting_steps(run.trace, 30)  # the agent's own decision
    assert len(adapting) == 6 and all(d is not None and d <= 10 for d in adapting.values()), adapting
    assert run.diagnostics.events["detection_steps"] == list(adapting.values())
