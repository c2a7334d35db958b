# drake_insert params file (Table I names; see docs/SLM.md)
occt.v_Q: 7.86459659283763
occt.v_S: 105.5839736214505
occt.horizon_s: 0.7502300440279102
occt.rate_hz: 10.022719676735024
sia.alignment_offset_m: 0.018089337990121846
pim.num_samples: 936
pim.num_generations: 16
pim.population_size: 5
pim.num_elite: 5
pim.sigma_x_m: 0.00010620932527943002
pim.sigma_y_m: 0.00012598414578352045
