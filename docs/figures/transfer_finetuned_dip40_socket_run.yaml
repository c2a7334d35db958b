objective: drake_insert.learning.objectives.PimObjective
scenario: /work/wt-ft/scenarios/paper_cell.yaml
overrides:
- component.footprint=/work/wt-ft/models/parts/dip40_socket/dip40_socket.kicad_mod
tasks: 25
task_seed: 2024
max_trials: 20
scenario_sha256: 3718ef9e7fabfa42288ae8ee4f66bdcf1fefb22e7086eb1dcde45ddc23d15520
executor: SerialExecutor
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
fine_tune: true
range_fraction: 0.2
initial_sigma: 0.25
failure_reward: -200.0
initial_params:
  occt.v_Q: 9.357326685279828
  occt.v_S: 106.83238567626357
  occt.horizon_s: 0.7503031342773006
  occt.rate_hz: 11.318202308324889
  sia.alignment_offset_m: 0.0195175316059093
  pim.num_samples: 997
  pim.num_generations: 16
  pim.population_size: 6
  pim.num_elite: 6
  pim.sigma_x_m: 0.0001301433032358097
  pim.sigma_y_m: 0.00013250557990898332
