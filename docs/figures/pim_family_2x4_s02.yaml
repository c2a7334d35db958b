variants:
- name: 2x4 s0.2
  set:
  - perception.sigma_x_m=0.0002
  - perception.sigma_y_m=0.0002
  - pim.sigma_x_m=0.0002
  - pim.sigma_y_m=0.0002
