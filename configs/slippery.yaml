# The paper's experiment on a slippery lake: throughout, a move goes perpendicular to the action with
# probability 0.05 (half to each side, like Gymnasium's is_slippery), plus the paper's stride shift.
experiment:
  methods: [q_learning, shield, fear_field]
  trials: 50
  seed: 0
  bootstrap_resamples: 10000

env:
  map_name: paper10x10       # or `desc: [...]`, or `generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 0}`
  schedule: [[350, {stride: 1, slip: 0.05}], [200, {stride: 2, slip: 0.05}], [150, {stride: 1, slip: 0.05}]]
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
  release_evidence: all      # the paper's rule, as STOCHASTIC.md measured it
  pretrain_samples: 1000
  pretrain_max_rounds: 10
