# Look-ahead on Gymnasium's slippery lake (PROBABILISTIC.md, "Look-ahead on the slippery lake"): the recommended
# Fear Field (configs/robust.yaml's `recommended` keys over configs/slippery_lake.yaml's agent) at horizon 1, as
# `fear_field`, and at horizon 2 beside it, paired by trial. Horizon 2 was tried on seed 0 (with 4) and is
# confirmed on seed 1:
#   fearfield-reproduce --config configs/slippery_lookahead.yaml --seed 1 --out runs/slippery_lookahead
#   python benchmarks/run_returns.py runs/slippery_lookahead horizon_2:fear_field
experiment:
  methods:
  - fear_field
  - name: horizon_2
    method: fear_field
    agent:
      horizon: 2
  trials: 50
  seed: 1
  bootstrap_resamples: 10000
env:
  gymnasium: FrozenLake-v1/8x8-slippery
  schedule:
  - - 700
    - 1
  max_episode_steps: 100
agent:
  model: categorical
  risk: 0.05
  false_alarm_rate: 0.001
  learning_rate: 0.4
  discount_factor: 0.999
  epsilon_start: 0.4
  epsilon_decay: 5.0e-05
  epsilon_floor: 0.0
  shield_penalty: -10.0
  fear_field_penalty: -2.0
  hidden_units: 12
  buffer_size: 1000
  batch_size: 6
  epochs: 100
  model_learning_rate: 0.001
  n_dataset: 1000
  n_steps: 800
  mismatch_threshold: 0.0
  pretrain_samples: 1000
  pretrain_max_rounds: 10
  move_set: displacements
  hazard_memory: true
  health_window: 3000
