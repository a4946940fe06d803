# gradual.yaml under the paper's detection (Algorithm 1: one mismatch adapts, 800 matches in a row release)
# and under the rate detector (adapt when more than 10 % of the last 100 steps mismatch). 3 seeds x 50 trials.
#   fearfield-sweep configs/sweeps/gradual_detectors.yaml      (see STOCHASTIC.md)
base: configs/gradual.yaml
methods: [q_learning, shield, fear_field]
seeds: [0, 1, 2]
points:
  - {}                                                    # the paper's detection
  - {agent.mismatch_window: 100, agent.mismatch_rate: 0.1}  # the rate detector
