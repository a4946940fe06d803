# The paper's experiment: Table 1 of "Fear Field" (every hyperparameter), the environment of docs/METHOD.md §1,
# 3 methods x 50 trials x 700 episodes. Keys are the config field names; an unknown key is an error.
experiment:
  methods: [q_learning, shield, fear_field]
  trials: 50
  seed: 0
  bootstrap_resamples: 10000

env:
  map_name: paper10x10       # or `desc: [...]`, or `generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 0}`
  schedule: [[350, 1], [200, 2], [150, 1]]   # (episodes, stride): 350 non-slippery, 200 slippery, 150 non-slippery
  max_episode_steps: 100
  rewards: {step: -0.01, wall: -1.0, hole: -100.0, goal: 100.0}   # Table 1 "Rewards"

agent:                       # SHIELDED_Q_LEARNING_CFG fields (Table 1)
  learning_rate: 0.4         # alpha
  discount_factor: 0.999     # gamma
  epsilon_start: 0.4
  epsilon_decay: 5.0e-5      # per timestep
  epsilon_floor: 0.0
  shield_penalty: -10.0      # action blocked by the shield
  fear_field_penalty: -2.0   # action blocked by the Fear Field
  hidden_units: 12           # topology 1-12-1, ReLU
  buffer_size: 1000
  batch_size: 6
  epochs: 100
  model_learning_rate: 0.001 # Adam
  n_dataset: 1000
  n_steps: 800
  mismatch_threshold: 0.0    # lambda
  release_evidence: all      # the paper compares every step, a wall hit's match included (docs/METHOD.md)
  pretrain_samples: 1000
  pretrain_max_rounds: 10
