# The paper's Table 4: effects of model parameter uncertainty, one parameter at a time, on the sensitivity
# case (OEI, 14,000 lb, kappa 40 deg, V_c = 0, h_c = 40 ft, 11 nodes). Values from the table; the paper's
# results are withheld from us, so this sweep is the check. Every perturbed chain starts from the nominal
# solution (continuation in parameter space).
name: table4_parameters
description: "Table 4: one-at-a-time parameter perturbations on the OEI 14,000 lb, kappa 40 deg case"
axes:
  case: [oei]
  weight_lb: [14000]
  omega_min: [0.78]
  kappa_deg: [40]
  nodes: [11]
reference: {V_c_kn: 0, h_c_ft: 40}
# Table 4's first row, "u_max, nominal 40, values 60 and 20", is read as u_cr (eq. 15, 40 ft/s in the
# Appendix): the touchdown bound u_max is 100 ft/s (Appendix) and inactive at this point (configs/xv15.yaml).
sensitivities: true  # Table 4 from one solve: the first-order prediction beside the re-solves
perturbations:
  u_cr_ft_s: [60, 20]
  K_ind: [1.20, 1.05]
  c_d: [0.03, 0.01]
  eta_p: [0.9, 1.0]
  eta_ss: [1.0, 0.5]
  eta_i: [2.0, 1.0]
  eta_hs: [1.0, 0.7]
