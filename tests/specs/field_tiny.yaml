# A tiny margin field for the tests: 3 speeds x 4 heights of Fig. 4's diagram at 14,000 lb (OEI, 11 nodes).
name: field_tiny
description: "margin field, OEI 14,000 lb, Omega_min 0.78, 11 nodes, 3 x 4 starts"
axes:
  case: [oei]
  weight_lb: [14000]
  omega_min: [0.78]
  nodes: [11]
  speed_kn: [0, 10, 30]
  height_ft: [5, 40, 120, 250]
