variants:
- name: 3x6 d0.2
  set:
  - component.rows=3
  - component.columns=6
  - component.body_size_m=[0.0155, 0.0175, 0.004]
- name: 2x10 d0.25 s0.15
  set:
  - component.rows=2
  - component.columns=10
  - board.hole_diameter_m=0.0011
  - component.body_size_m=[0.0265, 0.01, 0.004]
  - perception.sigma_x_m=0.00015
  - perception.sigma_y_m=0.00015
  - pim.sigma_x_m=0.00015
  - pim.sigma_y_m=0.00015
