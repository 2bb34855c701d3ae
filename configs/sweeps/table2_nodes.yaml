# The paper's Table 2: effect of the number of nodes. OEI, 14,000 lb, kappa 40 deg, V_c = 0, h_c = 40 ft.
# Paper: N = 11, 16, 21 -> h0 72.9, 71.6, 70.9 ft; V0 14.3, 13.7, 13.5 kn (configs/paper_targets.yaml).
# Refinement may cluster the N nodes but never add any, so each row is an N-node answer; several cold starts
# because this problem has local minima (hv tables also seeds rows from each other).
name: table2_nodes
description: "Table 2: OEI 14,000 lb, kappa 40 deg, h_c 40 ft, N = 11, 16, 21"
axes:
  case: [oei]
  weight_lb: [14000]
  omega_min: [0.78]
  kappa_deg: [40]
  nodes: [11, 16, 21]
reference: {V_c_kn: 0, h_c_ft: 40}
solver:
  max_nodes: 0
  multistart: true
  tf_guesses_s: [4, 8, 16, 28]
