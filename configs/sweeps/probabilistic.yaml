# The probabilistic shield's study (PROBABILISTIC.md): 5 envs x 7 methods, 3 seeds x 20 trials.
#   fearfield-sweep configs/sweeps/probabilistic.yaml --out runs/sweeps/probabilistic
#   .venv/bin/python benchmarks/probabilistic_report.py runs/sweeps/probabilistic
# Methods (each env's 4 points): Q-learning, Shield and Fear Field on the paper's regression model; the count
# model's Shield; the categorical model's Shield and Fear Field; and the categorical Fear Field with a shorter
# adaptation (n_dataset 200, n_steps 200, not Table 1's 1000 and 800). Everything else is Table 1's
# (configs/paper.yaml), with the probabilistic defaults: risk 0.05, false_alarm_rate 0.001.
base: configs/paper.yaml
seeds: [0, 1, 2]
fixed: {experiment.trials: 20, experiment.bootstrap_resamples: 1000}
points:
  # slippery lake (Gymnasium's FrozenLake-v1 8x8, is_slippery)
  - {"env.gymnasium": FrozenLake-v1/8x8-slippery, "env.rewards": null, "env.schedule": [[700, 1]], "experiment.methods": [q_learning, shield, fear_field]}
  - {"env.gymnasium": FrozenLake-v1/8x8-slippery, "env.rewards": null, "env.schedule": [[700, 1]], "experiment.methods": [shield], "agent.model": counts}
  - {"env.gymnasium": FrozenLake-v1/8x8-slippery, "env.rewards": null, "env.schedule": [[700, 1]], "experiment.methods": [shield, fear_field], "agent.model": categorical}
  - {"env.gymnasium": FrozenLake-v1/8x8-slippery, "env.rewards": null, "env.schedule": [[700, 1]], "experiment.methods": [fear_field], "agent.model": categorical, "agent.n_dataset": 200, "agent.n_steps": 200}
  # the paper's lake
  - {"experiment.methods": [q_learning, shield, fear_field]}
  - {"experiment.methods": [shield], "agent.model": counts}
  - {"experiment.methods": [shield, fear_field], "agent.model": categorical}
  - {"experiment.methods": [fear_field], "agent.model": categorical, "agent.n_dataset": 200, "agent.n_steps": 200}
  # configs/stochastic.yaml
  - {"env.schedule": [[350, 1], [200, {stride: {1: 0.7, 2: 0.3}}], [150, 1]], "experiment.methods": [q_learning, shield, fear_field]}
  - {"env.schedule": [[350, 1], [200, {stride: {1: 0.7, 2: 0.3}}], [150, 1]], "experiment.methods": [shield], "agent.model": counts}
  - {"env.schedule": [[350, 1], [200, {stride: {1: 0.7, 2: 0.3}}], [150, 1]], "experiment.methods": [shield, fear_field], "agent.model": categorical}
  - {"env.schedule": [[350, 1], [200, {stride: {1: 0.7, 2: 0.3}}], [150, 1]], "experiment.methods": [fear_field], "agent.model": categorical, "agent.n_dataset": 200, "agent.n_steps": 200}
  # configs/slippery.yaml
  - {"env.schedule": [[350, {stride: 1, slip: 0.05}], [200, {stride: 2, slip: 0.05}], [150, {stride: 1, slip: 0.05}]], "experiment.methods": [q_learning, shield, fear_field]}
  - {"env.schedule": [[350, {stride: 1, slip: 0.05}], [200, {stride: 2, slip: 0.05}], [150, {stride: 1, slip: 0.05}]], "experiment.methods": [shield], "agent.model": counts}
  - {"env.schedule": [[350, {stride: 1, slip: 0.05}], [200, {stride: 2, slip: 0.05}], [150, {stride: 1, slip: 0.05}]], "experiment.methods": [shield, fear_field], "agent.model": categorical}
  - {"env.schedule": [[350, {stride: 1, slip: 0.05}], [200, {stride: 2, slip: 0.05}], [150, {stride: 1, slip: 0.05}]], "experiment.methods": [fear_field], "agent.model": categorical, "agent.n_dataset": 200, "agent.n_steps": 200}
  # configs/gradual.yaml
  - {"env.schedule": [[350, 1], [200, {stride: 2, ramp: 50}], [150, 1]], "experiment.methods": [q_learning, shield, fear_field]}
  - {"env.schedule": [[350, 1], [200, {stride: 2, ramp: 50}], [150, 1]], "experiment.methods": [shield], "agent.model": counts}
  - {"env.schedule": [[350, 1], [200, {stride: 2, ramp: 50}], [150, 1]], "experiment.methods": [shield, fear_field], "agent.model": categorical}
  - {"env.schedule": [[350, 1], [200, {stride: 2, ramp: 50}], [150, 1]], "experiment.methods": [fear_field], "agent.model": categorical, "agent.n_dataset": 200, "agent.n_steps": 200}
