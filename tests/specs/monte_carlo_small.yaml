# A small real Monte Carlo store for the slow report test: 6 joint samples of two Table 4 parameters on the
# upper branch of the OEI 14,000 lb diagram (configs/sweeps/monte_carlo.yaml has 64 samples of six).
name: monte_carlo_small
description: "test: Monte Carlo, OEI 14,000 lb, kappa 20/40/60 deg, 6 samples of K_ind and eta_p"
vehicle: ../../configs/xv15.yaml
axes:
  case: [oei]
  weight_lb: [14000]
  omega_min: [0.78]
  kappa_deg: [20, 40, 60]
  nodes: [11]
reference: {V_c_kn: 0, h_c_ft: 40}
monte_carlo:
  samples: 6
  seed: 7
  parameters:
    K_ind: {distribution: triangular, low: 1.05, mode: 1.15, high: 1.20}
    eta_p: {distribution: uniform, low: 0.90, high: 1.0}
trim: {speeds_kn: [0]}
