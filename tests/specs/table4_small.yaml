# A small real Table 4 store for the slow report test: the sensitivity case (OEI, 14,000 lb, kappa 40 deg,
# h_c 40 ft, 11 nodes) with two parameters perturbed both ways (configs/sweeps/table4_parameters.yaml has all seven).
name: table4_small
description: "test: Table 4 on the sensitivity case, K_ind and eta_p only"
vehicle: ../../configs/xv15.yaml
axes:
  case: [oei]
  weight_lb: [14000]
  omega_min: [0.78]
  kappa_deg: [40]
  nodes: [11]
reference: {V_c_kn: 0, h_c_ft: 40}
perturbations:
  K_ind: [1.20, 1.05]
  eta_p: [0.9, 1.0]
trim: {speeds_kn: [0]}
