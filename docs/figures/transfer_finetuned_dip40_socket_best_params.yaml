# drake_insert params file (Table I names; see docs/SLM.md)
occt.v_Q: 9.357326685279828
occt.v_S: 106.83238567626357
occt.horizon_s: 0.7503031342773006
occt.rate_hz: 11.318202308324889
sia.alignment_offset_m: 0.0195175316059093
pim.num_samples: 984
pim.num_generations: 15
pim.population_size: 4
pim.num_elite: 4
pim.sigma_x_m: 0.0001301433032358097
pim.sigma_y_m: 0.00013250557990898332
