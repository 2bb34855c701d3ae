# Monte Carlo at scale: 1,000 joint draws of the seven Table 4 parameters (after the nominal set, sample 0)
# x 5 rays x two OEI weights, h_c fixed at 40 ft, 11 nodes: 2 x 1,001 x 5 = 10,010 points.
#
# Distributions, bounded by Table 4's ranges (configs/sweeps/table4_parameters.yaml), triangular about the
# nominal of configs/xv15.yaml where the table's range is asymmetric about it, uniform where the table
# brackets the parameter without a preferred value:
#   K_ind      triangular 1.05 .. 1.15 .. 1.20   (Table 4: 1.05, 1.20; nominal 1.15, the Appendix's)
#   c_d        triangular 0.01 .. 0.015 .. 0.03  (Table 4: 0.01, 0.03)
#   eta_p      uniform    0.90 .. 1.00           (Table 4: 0.9, 1.0)
#   eta_ss     triangular 0.5 .. 0.75 .. 1.0     (Table 4: 0.5, 1.0)
#   eta_i      triangular 1.0 .. 1.5 .. 2.0      (Table 4: 1.0, 2.0)
#   eta_hs     triangular 0.7 .. 0.9 .. 1.0      (Table 4: 0.7, 1.0)
#   u_cr_ft_s  triangular 20 .. 40 .. 60 ft/s    (Table 4's "u_max 20, 60" read as u_cr, nominal 40)
# The draws are the same as any other spec with this seed and these parameters (sample i is draw i-1).
#
# Options for speed, checked against the paper-style settings (branch search, sweep back) on a sample of
# draws (docs/measurements.md, "Monte Carlo at scale"): every sample's chain starts from the nominal chain's
# first solution and runs outward once (no branch search, no sweep back), 256 points in flight at a time;
# the client keeps no trajectory or solution of a written point. The quantiles are judged every 100 samples
# and the sweep stops submitting once two successive batches move every quantile less than 2 ft and 1 kn.
name: monte_carlo_1000
description: "Monte Carlo at scale: OEI 13,000 and 14,000 lb, 5 rays, nominal + 1,000 joint draws of Table 4's parameters"
axes:
  case: [oei]
  weight_lb: [13000, 14000]
  omega_min: [0.78]
  kappa_deg: [10, 25, 40, 55, 70]
  nodes: [11]
reference: {V_c_kn: 0, h_c_ft: 40}
monte_carlo:
  samples: 1000
  seed: 20261212
  parameters:
    K_ind: {distribution: triangular, low: 1.05, mode: 1.15, high: 1.20}
    c_d: {distribution: triangular, low: 0.01, mode: 0.015, high: 0.03}
    eta_p: {distribution: uniform, low: 0.90, high: 1.0}
    eta_ss: {distribution: triangular, low: 0.5, mode: 0.75, high: 1.0}
    eta_i: {distribution: triangular, low: 1.0, mode: 1.5, high: 2.0}
    eta_hs: {distribution: triangular, low: 0.7, mode: 0.9, high: 1.0}
    u_cr_ft_s: {distribution: triangular, low: 20, mode: 40, high: 60}
  stop_when_stable: {batch: 100, tolerance_ft: 2.0, tolerance_kn: 1.0}
solver: {branch_search: false, max_wall_time_s: 30}
continuation: {start_kappa_deg: 40, points_per_task: 5, sweep_back: false, max_points_in_flight: 256}
trim: {speeds_kn: [0]}
# The linearized band (the nominal sample's sensitivities and the parameters' covariance) beside the sampled one.
sensitivities: true
