# A small sweep for a first run and for CI-sized checks: one OEI diagram at 14,000 lb, 11 nodes,
# five rays from the paper's sensitivity reference point (V_c = 0, h_c = 40 ft). A few minutes on 2 cores.
name: quick
description: "OEI, 14,000 lb, Omega_min 0.78, 11 nodes, kappa 20-80 deg (5 rays)"
axes:
  case: [oei]
  weight_lb: [14000]
  omega_min: [0.78]
  kappa_deg: {start: 20, stop: 80, count: 5}
  nodes: [11]
reference:
  V_c_kn: 0
  h_c_ft: 40
