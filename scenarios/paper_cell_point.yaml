# The paper's cell for fast runs (learning, campaigns, quick checks): point contact, a
# 4 ms plant step and the F/T sensor and OCCT goal poll at 250 Hz; everything else as in
# paper_cell.yaml (docs/STATION.md compares the two, side by side). Every field not given
# here takes its default from drake_insert/scenario.py.
random_seed: 0
plant:
  time_step: 0.004
  discrete_contact_approximation: lagged
  contact_model: point
ft_sensor:
  rate_hz: 250.0
occt:
  goal_poll_period_s: 0.004
component:
  rows: 2
  columns: 4
  pitch_along_row_m: 0.00254
  pitch_across_rows_m: 0.00762
  pin_diameter_m: 0.0006
  pin_length_m: 0.003
board:
  hole_diameter_m: 0.001
  thickness_m: 0.0016
  position_m: [0.65, 0.20, 0.10]
defects:
  p_bend: 0.125
  rho_max_m: 0.0003
perception:
  sigma_x_m: 0.0001
  sigma_y_m: 0.0001
  # The board's yaw error. 0 here, as in the paper (a translation error only). The camera
  # class above (fiducials found to 0.1 mm, 50 mm apart on the board) has 0.0028 rad
  # (components.CAMERA_CLASS_SIGMA_YAW_RAD; docs/PARTS.md, "Yaw"); set pim.sigma_yaw_rad
  # too for PIM to search (x, y, theta).
  sigma_yaw_rad: 0.0
# PIM's prior on the true board pose about the perceived one is the camera's calibrated
# error (perception above). Table I's default 0.3 mm is where SLM starts its search; a
# prior three times wider than the camera makes PIM search far from the holes (docs/PIM.md).
pim:
  sigma_x_m: 0.0001
  sigma_y_m: 0.0001
driver:
  rate_hz: 125.0
  latency_s: 0.008
