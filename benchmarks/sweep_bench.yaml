# The sweep of benchmarks/bench_sweep.py: 384 OEI points (4 weights x 4 Omega_min x 24 rays), 11 nodes,
# refinement limited to node clustering so that every structure is built before the clock starts.
name: sweep_bench
description: "benchmark: OEI, 13,000-14,500 lb, Omega_min 0.70-0.82, 11 nodes, kappa -80..80 (24 rays)"
vehicle: ../configs/xv15.yaml
axes:
  case: [oei]
  weight_lb: [13000, 13500, 14000, 14500]
  omega_min: [0.70, 0.74, 0.78, 0.82]
  kappa_deg: {start: -80, stop: 80, count: 24}
  nodes: [11]
reference: {V_c_kn: 0, h_c_ft: 60}
solver:
  max_nodes: 11
  coarse_first: false
