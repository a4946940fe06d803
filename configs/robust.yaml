# The recommended configuration: the paper's experiment (configs/paper.yaml, Table 1, unchanged) with one more
# entry, `recommended`, the Fear Field with the recommended shield. The `recommended` variant's agent keys are the
# one record of the recommended shield: `fearfield_skrl.presets.preset_settings("recommended")` reads them, and
# the Gymnasium wrappers (`FearFieldShield`, `FearFieldShieldVector`) start from them by default.
#
# They were fixed on the hard-env suite's development seed (SAFETY.md) before any confirmation ran, and confirmed
# on seeds they never saw: the hard-env suite's held-out envs (SAFETY.md), the robustness benchmark's 69 cells
# (ROBUSTNESS.md, "Recommended settings") and this lake (REPRODUCE.md, "The recommended configuration").
# Its three plain methods give configs/paper.yaml's rows byte for byte; the run's paired comparisons put
# `recommended` against the paper's Fear Field on the same trials.
experiment:
  methods:
    - q_learning
    - shield
    - fear_field
    - name: recommended      # the recommended shield (read from here by `preset="recommended"`, the wrappers' default)
      method: fear_field
      agent:
        model: categorical         # a distribution over moves, not the paper's one predicted move
        move_set: displacements    # every (drow, dcol) within a radius that grows as landings need: strides,
                                   # slips, winds, diagonals
        hazard_memory: true        # an action the trial saw fail keeps failing until its posterior says otherwise
        health_window: 3000        # the health monitor: warn once per trial when the shield is failing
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
