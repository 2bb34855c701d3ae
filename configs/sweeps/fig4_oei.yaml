# The paper's Fig. 4: H-V diagrams with one engine inoperative (OEI), W = 12,000-15,000 lb, Omega_min = 0.78,
# 11 equally spaced nodes (the paper's choice, Section VIII), V_c = 0.
# h_c: "approximately in the middle of the high-hover and low-hover points" (paper, Section III): 'auto' finds
# the unsafe hover interval of each diagram by hover checks and puts h_c in its middle (model/ocp/reference.py);
# where hover is safe at every height the store says so (reference_status, and the points' status no_region).
name: fig4_oei
description: "Fig. 4: OEI H-V diagrams, 12,000-15,000 lb, Omega_min 0.78, 11 nodes, kappa -85..85 deg"
axes:
  case: [oei]
  weight_lb: [12000, 13000, 14000, 15000]
  omega_min: [0.78]
  kappa_deg: {start: -85, stop: 85, count: 18}
  nodes: [11]
reference:
  V_c_kn: 0
  h_c_ft: auto
solver:
  mesh_check: true
