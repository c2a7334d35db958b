variants:
- name: 3x6 d0.2
  set:
  - component.rows=3
  - component.columns=6
  - component.body_size_m=[0.0155, 0.0175, 0.004]
