# The calibration study of issue 7 (docs/measurements.md, "Calibration study"): the two readings of u_max
# (Appendix 100 ft/s; Table 4's nominal 40) crossed with the rotor inertia I_R over its plausible range (both
# rotors' blades alone give about 2 x 310 = 620 slug ft^2; one rotor's blades 310; the earlier nominal 700),
# scored against Tables 1-3 and the paper's findings. Run: hv calibration-study configs/calibration/study.yaml
name: calibration_study
description: "u_max {40, 100} ft/s x I_R {310, 450, 700} slug ft^2 against Tables 1-3 and the paper's findings"
nodes: 11
candidates:
  u_f_max_ft_s: [40.0, 100.0]
  I_R_slug_ft2: [310.0, 450.0, 700.0]
findings:
  oei_safe_weight: {low_lb: 10500.0, high_lb: 14500.0, tolerance_lb: 50.0, below_lb: 12000.0}
  aei: {weights_lb: [11000.0, 13000.0, 15000.0], omega_min: 0.6, kappa_deg: 0.0}
  aei_078: {weight_lb: 13000.0, omega_min: 0.78}
