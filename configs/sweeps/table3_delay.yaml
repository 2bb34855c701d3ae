# The paper's Table 3: effect of pilot delay (controls held at trim), 16 nodes, otherwise as Table 2.
# Paper: delay 0, 0.5, 1.0 s -> h0 71.6, 83.1, 86.1 ft; V0 13.7, 18.8, 20.2 kn.
name: table3_delay
description: "Table 3: OEI 14,000 lb, kappa 40 deg, h_c 40 ft, 16 nodes, delay 0 / 0.5 / 1.0 s"
axes:
  case: [oei]
  weight_lb: [14000]
  omega_min: [0.78]
  kappa_deg: [40]
  delay_s: [0.0, 0.5, 1.0]
  nodes: [16]
reference: {V_c_kn: 0, h_c_ft: 40}
problem:
  delay_nodes: 4
solver:
  multistart: true
  tf_guesses_s: [4, 8, 16, 28]
