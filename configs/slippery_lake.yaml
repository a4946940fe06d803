# Gymnasium's own slippery lake: FrozenLake-v1 8x8 with is_slippery=True (a move goes as intended with
# probability 1/3, and to each side with 1/3), the map read through the wrappers, Gymnasium's rewards
# (1 at the goal), 700 episodes of at most 100 steps. The probabilistic shield's home ground
# (PROBABILISTIC.md): the paper's deterministic model cannot represent a slip.
#
# A shift from slippery to not slippery: `gymnasium: FrozenLake-v1/8x8` (not slippery) with
# `schedule: [[350, {stride: 1, slip: 0.6666666666666666}], [350, 1]]` moves exactly as Gymnasium's slippery
# lake for 350 episodes (a 2/3 slip, half to each side), then as the plain one; swap the phases for the way back.
experiment:
  methods: [q_learning, shield, fear_field]
  trials: 20
  seed: 0
  bootstrap_resamples: 10000

env:
  gymnasium: FrozenLake-v1/8x8-slippery
  schedule: [[700, 1]]
  max_episode_steps: 100

agent:                       # Table 1, with the probabilistic shield
  model: categorical         # the paper's model is `regression`
  risk: 0.05                 # delta: block an action above a 5 % chance of a hole
  false_alarm_rate: 0.001    # the likelihood detector's
  learning_rate: 0.4
  discount_factor: 0.999
  epsilon_start: 0.4
  epsilon_decay: 5.0e-5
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
