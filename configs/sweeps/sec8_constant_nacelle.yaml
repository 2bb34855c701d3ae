# The paper's Section VIII, nacelle control: the nacelle held at one optimized angle for the whole flight
# (eq. 47's rate limit replaced by a constant parameter). The paper: diagrams with slower or constant nacelle
# control "are somewhat larger". OEI 14,000 lb, Omega_min 0.78, 11 nodes; the nominal is fig4_oei's 14,000 lb.
name: sec8_constant_nacelle
description: "Sec. VIII: constant optimized nacelle angle, OEI 14,000 lb, Omega_min 0.78, 11 nodes"
axes:
  case: [oei]
  weight_lb: [14000]
  omega_min: [0.78]
  kappa_deg: {start: -85, stop: 85, count: 18}
  nodes: [11]
reference:
  V_c_kn: 0
  h_c_ft: auto
problem:
  constant_nacelle: true
