# drake_insert params file (Table I names; see docs/SLM.md)
occt.v_Q: 8.74032109336147
occt.v_S: 101.47081599510942
occt.horizon_s: 0.8174110910765391
occt.rate_hz: 12.943197720693904
sia.alignment_offset_m: 0.01734441402040151
pim.num_samples: 1000
pim.num_generations: 14
pim.population_size: 4
pim.num_elite: 4
pim.sigma_x_m: 9.160538879385527e-05
pim.sigma_y_m: 0.00011166889878004457
