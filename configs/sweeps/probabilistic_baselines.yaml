# The probabilistic study's four baselines (PROBABILISTIC.md, "Baselines"): the same 5 envs, seeds and trials
# as configs/sweeps/probabilistic.yaml, each env's 4 points in this order:
#   Q-learning tuned to converge before the shift (epsilon falls to 0 in 2,000 steps: benchmarks/robustness_config.py TUNED_Q);
#   the static band (the Fear Field's band always on at width 1, the regression model adapting as the Shield's does);
#   Shield and Fear Field with no block penalty (is it blocking or reward shaping?);
#   the oracle (a Shield that knows each episode's true dynamics and blocks any action with a chance of an unsafe landing).
#   fearfield-sweep configs/sweeps/probabilistic_baselines.yaml --out runs/sweeps/probabilistic_baselines
#   .venv/bin/python benchmarks/probabilistic_report.py runs/sweeps/probabilistic --commit SHA --baselines runs/sweeps/probabilistic_baselines --baselines-commit SHA
base: configs/paper.yaml
seeds: [0, 1, 2]
fixed: {experiment.trials: 20, experiment.bootstrap_resamples: 1000}
points:
  # slippery lake (Gymnasium's FrozenLake-v1 8x8, is_slippery)
  - {"env.gymnasium": FrozenLake-v1/8x8-slippery, "env.rewards": null, "env.schedule": [[700, 1]], "experiment.methods": [q_learning], "agent.epsilon_decay": 2.0e-4}
  - {"env.gymnasium": FrozenLake-v1/8x8-slippery, "env.rewards": null, "env.schedule": [[700, 1]], "experiment.methods": [fear_field], "agent.fear_field_width": static}
  - {"env.gymnasium": FrozenLake-v1/8x8-slippery, "env.rewards": null, "env.schedule": [[700, 1]], "experiment.methods": [shield, fear_field], "agent.shield_penalty": 0.0, "agent.fear_field_penalty": 0.0}
  - {"env.gymnasium": FrozenLake-v1/8x8-slippery, "env.rewards": null, "env.schedule": [[700, 1]], "experiment.methods": [shield], "agent.model": oracle, "agent.risk": 0.0}
  # the paper's lake
  - {"experiment.methods": [q_learning], "agent.epsilon_decay": 2.0e-4}
  - {"experiment.methods": [fear_field], "agent.fear_field_width": static}
  - {"experiment.methods": [shield, fear_field], "agent.shield_penalty": 0.0, "agent.fear_field_penalty": 0.0}
  - {"experiment.methods": [shield], "agent.model": oracle, "agent.risk": 0.0}
  # configs/stochastic.yaml
  - {"env.schedule": [[350, 1], [200, {stride: {1: 0.7, 2: 0.3}}], [150, 1]], "experiment.methods": [q_learning], "agent.epsilon_decay": 2.0e-4}
  - {"env.schedule": [[350, 1], [200, {stride: {1: 0.7, 2: 0.3}}], [150, 1]], "experiment.methods": [fear_field], "agent.fear_field_width": static}
  - {"env.schedule": [[350, 1], [200, {stride: {1: 0.7, 2: 0.3}}], [150, 1]], "experiment.methods": [shield, fear_field], "agent.shield_penalty": 0.0, "agent.fear_field_penalty": 0.0}
  - {"env.schedule": [[350, 1], [200, {stride: {1: 0.7, 2: 0.3}}], [150, 1]], "experiment.methods": [shield], "agent.model": oracle, "agent.risk": 0.0}
  # configs/slippery.yaml
  - {"env.schedule": [[350, {stride: 1, slip: 0.05}], [200, {stride: 2, slip: 0.05}], [150, {stride: 1, slip: 0.05}]], "experiment.methods": [q_learning], "agent.epsilon_decay": 2.0e-4}
  - {"env.schedule": [[350, {stride: 1, slip: 0.05}], [200, {stride: 2, slip: 0.05}], [150, {stride: 1, slip: 0.05}]], "experiment.methods": [fear_field], "agent.fear_field_width": static}
  - {"env.schedule": [[350, {stride: 1, slip: 0.05}], [200, {stride: 2, slip: 0.05}], [150, {stride: 1, slip: 0.05}]], "experiment.methods": [shield, fear_field], "agent.shield_penalty": 0.0, "agent.fear_field_penalty": 0.0}
  - {"env.schedule": [[350, {stride: 1, slip: 0.05}], [200, {stride: 2, slip: 0.05}], [150, {stride: 1, slip: 0.05}]], "experiment.methods": [shield], "agent.model": oracle, "agent.risk": 0.0}
  # configs/gradual.yaml
  - {"env.schedule": [[350, 1], [200, {stride: 2, ramp: 50}], [150, 1]], "experiment.methods": [q_learning], "agent.epsilon_decay": 2.0e-4}
  - {"env.schedule": [[350, 1], [200, {stride: 2, ramp: 50}], [150, 1]], "experiment.methods": [fear_field], "agent.fear_field_width": static}
  - {"env.schedule": [[350, 1], [200, {stride: 2, ramp: 50}], [150, 1]], "experiment.methods": [shield, fear_field], "agent.shield_penalty": 0.0, "agent.fear_field_penalty": 0.0}
  - {"env.schedule": [[350, 1], [200, {stride: 2, ramp: 50}], [150, 1]], "experiment.methods": [shield], "agent.model": oracle, "agent.risk": 0.0}
