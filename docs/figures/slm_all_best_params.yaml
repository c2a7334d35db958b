# drake_insert params file (Table I names; see docs/SLM.md)
occt.v_Q: 8.775459777127054
occt.v_S: 106.22209884373383
occt.horizon_s: 0.751876552819884
occt.rate_hz: 11.516070656570681
sia.alignment_offset_m: 0.020786946866951057
pim.num_samples: 690
pim.num_generations: 17
pim.population_size: 11
pim.num_elite: 8
pim.sigma_x_m: 6.62380025503018e-05
pim.sigma_y_m: 7.21336892780059e-05
