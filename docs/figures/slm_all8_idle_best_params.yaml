# drake_insert params file (Table I names; see docs/SLM.md)
occt.v_Q: 8.082335760819547
occt.v_S: 99.686408441931
occt.horizon_s: 0.8421419901365818
occt.rate_hz: 13.07302648169221
sia.alignment_offset_m: 0.01831736500286135
pim.num_samples: 979
pim.num_generations: 16
pim.population_size: 3
pim.num_elite: 3
pim.sigma_x_m: 0.0001160842938897524
pim.sigma_y_m: 6.843370933935158e-05
