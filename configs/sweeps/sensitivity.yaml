# The sensitivity study the paper leaves open ("how the values of the hyperparameters regarding the Shielded RL
# and Fear Field frameworks affect the safety constraint violation rate"): one parameter at a time around
# Table 1 (configs/paper.yaml), an epsilon floor > 0 (the paper's "small value of exploration rate"), and one
# 2-D grid, n_steps x n_dataset. 3 seeds x 50 trials x 700 episodes per point, Shield and Fear Field.
#   fearfield-sweep configs/sweeps/sensitivity.yaml      (results in runs/sweeps/sensitivity/, see SENSITIVITY.md)
base: configs/paper.yaml
methods: [shield, fear_field]
seeds: [0, 1, 2]
grid:
  agent.n_steps: [200, 400, 800, 1600]
  agent.n_dataset: [250, 500, 1000, 2000]
points:
  - {}                                   # Table 1 itself
  - {agent.n_steps: 100}
  - {agent.buffer_size: 250}
  - {agent.buffer_size: 500}
  - {agent.buffer_size: 2000}
  - {agent.shield_penalty: -1.0}
  - {agent.shield_penalty: -5.0}
  - {agent.shield_penalty: -50.0}
  - {agent.fear_field_penalty: -0.5}
  - {agent.fear_field_penalty: -1.0}
  - {agent.fear_field_penalty: -5.0}
  - {agent.fear_field_penalty: -10.0}
  - {agent.mismatch_threshold: 0.5}
  - {agent.mismatch_threshold: 1.0}
  - {agent.mismatch_threshold: 1.5}
  - {agent.epochs: 25}
  - {agent.epochs: 50}
  - {agent.epochs: 200}
  - {agent.hidden_units: 16}            # fewer than 12 units: some trials never pretrain exactly (SENSITIVITY.md)
  - {agent.hidden_units: 24}
  - {agent.epsilon_floor: 0.01}
  - {agent.epsilon_floor: 0.02}
  - {agent.epsilon_floor: 0.05}
