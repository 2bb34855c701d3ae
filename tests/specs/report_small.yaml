# A small real sweep for the report test (tests/test_report.py): one OEI diagram at 14,000 lb from the paper's
# sensitivity reference point (h_c 40 ft, so its kappa = 40 ray is also Table 2's N = 11 row), four rays that
# reach within 10 deg of both vertical rays (so the boundary closes on the V = 0 axis by extrapolation).
name: report_small
description: "test: OEI, 14,000 lb, Omega_min 0.78, 11 nodes, kappa -80/-30/40/80 deg, h_c 40 ft"
vehicle: ../../configs/xv15.yaml
axes:
  case: [oei]
  weight_lb: [14000]
  omega_min: [0.78]
  kappa_deg: [-80, -30, 40, 80]
  nodes: [11]
reference: {V_c_kn: 0, h_c_ft: 40}
trim: {speeds_kn: [0]}
