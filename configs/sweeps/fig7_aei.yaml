# The paper's Fig. 7: H-V diagrams with all engines inoperative (AEI), W = 11,000-15,000 lb, Omega_min = 0.6,
# 11 nodes, V_c = 0. The paper notes the AEI diagrams are large even at 11,000 lb and that with
# Omega_min = 0.78 the heights "increase drastically" toward kappa = 90 deg; rays near vertical are the hard
# ones, so the chains start at 20 deg and reach the vertical by continuation. h_c: 'auto', the middle of each
# diagram's unsafe hover interval (model/ocp/reference.py).
name: fig7_aei
description: "Fig. 7: AEI H-V diagrams, 11,000-15,000 lb, Omega_min 0.6, 11 nodes, kappa -85..85 deg"
axes:
  case: [aei]
  weight_lb: [11000, 12000, 13000, 14000, 15000]
  omega_min: [0.6]
  # Every 10 deg, and -60 as well: between -65 and -55 the low branch climbs from about 13 to 50 ft at 14,000 and
  # 15,000 lb (the knee), and t_f doubles there; the extra ray resolves it (docs/measurements.md, session 20).
  kappa_deg: [-85, -75, -65, -60, -55, -45, -35, -25, -15, -5, 5, 15, 25, 35, 45, 55, 65, 75, 85]
  nodes: [11]
reference:
  V_c_kn: 0
  h_c_ft: auto
solver:
  mesh_check: true
continuation:
  start_kappa_deg: 20
