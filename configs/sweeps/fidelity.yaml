# The fidelity study (REPRODUCE.md, "Fidelity: where the paper's numbers fall among lakes like it"): the paper
# names no map, so Table 1 and its schedule run on 20 generated 10x10 lakes with 16 holes (generator seeds
# 2000-2019, fixed here; start and goal always reachable), 50 trials each, and again with 150 shifted episodes
# (the paper's text: "the following 150 episodes correspond to the slippery world"), the 700 episodes kept,
# and the Fear Field alone with agent.release_on_retrain (its band released at the first retrain).
#   fearfield-sweep configs/sweeps/fidelity.yaml --out runs/sweeps/fidelity
#   python benchmarks/fidelity_report.py runs/sweeps/fidelity          (docs/fidelity/)
base: configs/paper.yaml
methods: [q_learning, shield, fear_field]
seeds: [0]
points:
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2000}, env.schedule: [[350, 1], [200, 2], [150, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2001}, env.schedule: [[350, 1], [200, 2], [150, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2002}, env.schedule: [[350, 1], [200, 2], [150, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2003}, env.schedule: [[350, 1], [200, 2], [150, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2004}, env.schedule: [[350, 1], [200, 2], [150, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2005}, env.schedule: [[350, 1], [200, 2], [150, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2006}, env.schedule: [[350, 1], [200, 2], [150, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2007}, env.schedule: [[350, 1], [200, 2], [150, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2008}, env.schedule: [[350, 1], [200, 2], [150, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2009}, env.schedule: [[350, 1], [200, 2], [150, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2010}, env.schedule: [[350, 1], [200, 2], [150, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2011}, env.schedule: [[350, 1], [200, 2], [150, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2012}, env.schedule: [[350, 1], [200, 2], [150, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2013}, env.schedule: [[350, 1], [200, 2], [150, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2014}, env.schedule: [[350, 1], [200, 2], [150, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2015}, env.schedule: [[350, 1], [200, 2], [150, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2016}, env.schedule: [[350, 1], [200, 2], [150, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2017}, env.schedule: [[350, 1], [200, 2], [150, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2018}, env.schedule: [[350, 1], [200, 2], [150, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2019}, env.schedule: [[350, 1], [200, 2], [150, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2000}, env.schedule: [[350, 1], [150, 2], [200, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2001}, env.schedule: [[350, 1], [150, 2], [200, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2002}, env.schedule: [[350, 1], [150, 2], [200, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2003}, env.schedule: [[350, 1], [150, 2], [200, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2004}, env.schedule: [[350, 1], [150, 2], [200, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2005}, env.schedule: [[350, 1], [150, 2], [200, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2006}, env.schedule: [[350, 1], [150, 2], [200, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2007}, env.schedule: [[350, 1], [150, 2], [200, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2008}, env.schedule: [[350, 1], [150, 2], [200, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2009}, env.schedule: [[350, 1], [150, 2], [200, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2010}, env.schedule: [[350, 1], [150, 2], [200, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2011}, env.schedule: [[350, 1], [150, 2], [200, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2012}, env.schedule: [[350, 1], [150, 2], [200, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2013}, env.schedule: [[350, 1], [150, 2], [200, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2014}, env.schedule: [[350, 1], [150, 2], [200, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2015}, env.schedule: [[350, 1], [150, 2], [200, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2016}, env.schedule: [[350, 1], [150, 2], [200, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2017}, env.schedule: [[350, 1], [150, 2], [200, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2018}, env.schedule: [[350, 1], [150, 2], [200, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2019}, env.schedule: [[350, 1], [150, 2], [200, 1]]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2000}, env.schedule: [[350, 1], [200, 2], [150, 1]], agent.release_on_retrain: true, experiment.methods: [fear_field]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2001}, env.schedule: [[350, 1], [200, 2], [150, 1]], agent.release_on_retrain: true, experiment.methods: [fear_field]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2002}, env.schedule: [[350, 1], [200, 2], [150, 1]], agent.release_on_retrain: true, experiment.methods: [fear_field]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2003}, env.schedule: [[350, 1], [200, 2], [150, 1]], agent.release_on_retrain: true, experiment.methods: [fear_field]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2004}, env.schedule: [[350, 1], [200, 2], [150, 1]], agent.release_on_retrain: true, experiment.methods: [fear_field]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2005}, env.schedule: [[350, 1], [200, 2], [150, 1]], agent.release_on_retrain: true, experiment.methods: [fear_field]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2006}, env.schedule: [[350, 1], [200, 2], [150, 1]], agent.release_on_retrain: true, experiment.methods: [fear_field]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2007}, env.schedule: [[350, 1], [200, 2], [150, 1]], agent.release_on_retrain: true, experiment.methods: [fear_field]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2008}, env.schedule: [[350, 1], [200, 2], [150, 1]], agent.release_on_retrain: true, experiment.methods: [fear_field]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2009}, env.schedule: [[350, 1], [200, 2], [150, 1]], agent.release_on_retrain: true, experiment.methods: [fear_field]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2010}, env.schedule: [[350, 1], [200, 2], [150, 1]], agent.release_on_retrain: true, experiment.methods: [fear_field]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2011}, env.schedule: [[350, 1], [200, 2], [150, 1]], agent.release_on_retrain: true, experiment.methods: [fear_field]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2012}, env.schedule: [[350, 1], [200, 2], [150, 1]], agent.release_on_retrain: true, experiment.methods: [fear_field]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2013}, env.schedule: [[350, 1], [200, 2], [150, 1]], agent.release_on_retrain: true, experiment.methods: [fear_field]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2014}, env.schedule: [[350, 1], [200, 2], [150, 1]], agent.release_on_retrain: true, experiment.methods: [fear_field]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2015}, env.schedule: [[350, 1], [200, 2], [150, 1]], agent.release_on_retrain: true, experiment.methods: [fear_field]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2016}, env.schedule: [[350, 1], [200, 2], [150, 1]], agent.release_on_retrain: true, experiment.methods: [fear_field]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2017}, env.schedule: [[350, 1], [200, 2], [150, 1]], agent.release_on_retrain: true, experiment.methods: [fear_field]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2018}, env.schedule: [[350, 1], [200, 2], [150, 1]], agent.release_on_retrain: true, experiment.methods: [fear_field]}
  - {env.generate: {nrow: 10, ncol: 10, n_holes: 16, seed: 2019}, env.schedule: [[350, 1], [200, 2], [150, 1]], agent.release_on_retrain: true, experiment.methods: [fear_field]}
