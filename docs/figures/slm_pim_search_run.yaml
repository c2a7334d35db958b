objective: drake_insert.learning.objectives.PimObjective
scenario: /work/wt-learn/scenarios/paper_cell.yaml
overrides: []
tasks: 50
task_seed: 2024
max_trials: 20
scenario_sha256: bdfe745f0651ff1be6379474b1fa9fc5f62035f99955d2c8ab34799e42842efd
executor: ProcessExecutor
metric_names:
- success_rate
- mean_trials
- t_comp_s
parameters:
- pim.num_samples
- pim.num_generations
- pim.population_size
- pim.num_elite
popsize: 8
group: pim
seed: 0
fine_tune: false
range_fraction: 0.2
initial_sigma: 0.25
failure_reward: -200.0
initial_params:
  occt.v_Q: 10.0
  occt.v_S: 100.0
  occt.horizon_s: 1.0
  occt.rate_hz: 10.0
  sia.alignment_offset_m: 0.015
  pim.num_samples: 500
  pim.num_generations: 10
  pim.population_size: 50
  pim.num_elite: 15
  pim.sigma_x_m: 0.0001
  pim.sigma_y_m: 0.0001
