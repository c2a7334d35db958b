# drake_insert params file (Table I names; see docs/SLM.md)
occt.v_Q: 10.0
occt.v_S: 100.0
occt.horizon_s: 1.0
occt.rate_hz: 10.0
sia.alignment_offset_m: 0.015
pim.num_samples: 989
pim.num_generations: 12
pim.population_size: 62
pim.num_elite: 11
pim.sigma_x_m: 0.0001
pim.sigma_y_m: 0.0001
