# The paper's Fig. 4: H-V diagrams with one engine inoperative (OEI), W = 12,000-15,000 lb, Omega_min = 0.78,
# 11 equally spaced nodes (the paper's choice, Section VIII), V_c = 0.
# h_c: the paper puts it "approximately in the middle of the high-hover and low-hover points" without listing
# the values (14,000 lb: 40 ft in Tables 2-4). Ours come from single-point probes of this model at
# kappa = +-88 deg (hv point ... --kappa 88 / -88): 13,000 lb low/high hover 29/79 ft, 14,000 lb 17/>134 ft.
# At 12,000 lb the reference points 20 and 40 ft were themselves safe (rho = 0): this model's 12,000 lb OEI
# diagram is small or absent near hover, which the analysis should report rather than hide.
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
  h_c_ft:
    oei: {12000: 30, 13000: 50, 14000: 60, 15000: 70}
