# the transferred set (slm_low_pim_best_params.yaml) with PIM's Sigma at the camera's 0.1 mm
occt.v_Q: 9.357326685279828
occt.v_S: 106.83238567626357
occt.horizon_s: 0.7503031342773006
occt.rate_hz: 11.318202308324889
sia.alignment_offset_m: 0.0195175316059093
pim.num_samples: 997
pim.num_generations: 16
pim.population_size: 6
pim.num_elite: 6
pim.sigma_x_m: 0.0001
pim.sigma_y_m: 0.0001
