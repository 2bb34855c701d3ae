# A small sweep for a first run (the README's main job) and a quick look: one OEI diagram at 14,000 lb,
# 11 nodes, nine rays from (V_c, h_c) covering the low-hover branch (kappa < 0), the knee (0) and the
# high-hover branch (kappa > 0); h_c in the middle of the unsafe hover interval, found first ('auto').
# Cost: nine solves of 1-3 s each and the hover checks of the reference search (docs/measurements.md).
name: quick
description: "OEI, 14,000 lb, Omega_min 0.78, 11 nodes, kappa -80..80 deg (9 rays), h_c auto"
axes:
  case: [oei]
  weight_lb: [14000]
  omega_min: [0.78]
  kappa_deg: {start: -80, stop: 80, count: 9}
  nodes: [11]
reference:
  V_c_kn: 0
  h_c_ft: auto
