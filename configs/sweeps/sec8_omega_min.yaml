# The paper's Section VIII, the minimum rotor speed bound: "as the lower bound on the rotor speed increases,
# the H-V diagram expands at all gross weights". OEI, 13,000 and 15,000 lb (the ends of Fig. 4's heavier
# half), Omega_min 0.70 / 0.78 (nominal) / 0.86, 11 nodes.
name: sec8_omega_min
description: "Sec. VIII: Omega_min 0.70/0.78/0.86, OEI 13,000 and 15,000 lb, 11 nodes"
axes:
  case: [oei]
  weight_lb: [13000, 15000]
  omega_min: [0.70, 0.78, 0.86]
  kappa_deg: {start: -85, stop: 85, count: 18}
  nodes: [11]
reference:
  V_c_kn: 0
  h_c_ft: auto
