# The paper's Section VIII, control rate limits: every rate limit of eq. 47 ten times larger. The paper: "a
# fairly significant difference is observed when increasing control rate limits by 10 times". OEI 14,000 lb,
# Omega_min 0.78, 11 nodes; the nominal is fig4_oei's 14,000 lb.
name: sec8_rate_limits
description: "Sec. VIII: control rate limits x10, OEI 14,000 lb, Omega_min 0.78, 11 nodes"
axes:
  case: [oei]
  weight_lb: [14000]
  omega_min: [0.78]
  kappa_deg: {start: -85, stop: 85, count: 18}
  nodes: [11]
reference:
  V_c_kn: 0
  h_c_ft: auto
problem:
  rate_scale: 10
