# best of the low and pim phases (drake_insert params file)
occt.v_Q: 9.357326685279828
occt.v_S: 106.83238567626357
occt.horizon_s: 0.7503031342773006
occt.rate_hz: 11.318202308324889
sia.alignment_offset_m: 0.0195175316059093
pim.num_samples: 710
pim.num_generations: 18
pim.population_size: 21
pim.num_elite: 8
pim.sigma_x_m: 6.537563755729953e-05
pim.sigma_y_m: 7.189542029324586e-05
