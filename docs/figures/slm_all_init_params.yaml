# the all phase's start: the low phase's best (slm_low_recorded_best_params.yaml), PIM's search
# from the pim phase (slm_low_pim_best_params.yaml), PIM's prior at the camera's 0.1 mm
occt.v_Q: 7.817880130490242
occt.v_S: 100.00033268339254
occt.horizon_s: 0.7577161127270745
occt.rate_hz: 11.626898286523645
sia.alignment_offset_m: 0.016515700851925236
pim.num_samples: 997
pim.num_generations: 16
pim.population_size: 6
pim.num_elite: 6
pim.sigma_x_m: 0.0001
pim.sigma_y_m: 0.0001
