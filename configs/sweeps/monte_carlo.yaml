# Monte Carlo uncertainty of the OEI 14,000 lb diagram's upper branch: the Table 4 parameters drawn jointly
# within the table's bounds (triangular about the nominal where the table's range is asymmetric, uniform for
# eta_p which the table brackets symmetrically). 64 samples x 3 rays; seed fixed for reproducibility.
name: monte_carlo
description: "Monte Carlo: OEI 14,000 lb, kappa 20/40/60 deg, 64 joint samples of the Table 4 parameters"
axes:
  case: [oei]
  weight_lb: [14000]
  omega_min: [0.78]
  kappa_deg: [20, 40, 60]
  nodes: [11]
reference: {V_c_kn: 0, h_c_ft: 40}
monte_carlo:
  samples: 64
  seed: 20261212
  parameters:
    K_ind: {distribution: triangular, low: 1.05, mode: 1.15, high: 1.20}
    c_d: {distribution: triangular, low: 0.01, mode: 0.015, high: 0.03}
    eta_p: {distribution: uniform, low: 0.90, high: 1.0}
    eta_ss: {distribution: triangular, low: 0.5, mode: 0.75, high: 1.0}
    eta_i: {distribution: triangular, low: 1.0, mode: 1.5, high: 2.0}
    eta_hs: {distribution: triangular, low: 0.7, mode: 0.9, high: 1.0}
