# The paper's Section VIII, pilot delay as whole diagrams (Table 3 gives one ray): OEI 14,000 lb,
# Omega_min 0.78, 11 nodes, delay 0 / 0.5 / 1.0 s with the controls held at trim during the delay.
# The paper: "assumed pilot delay times affect the size of a H-V diagram significantly". h_c per delay:
# the middle of that delay's unsafe hover interval.
name: sec8_delay
description: "Sec. VIII: pilot delay, OEI 14,000 lb, Omega_min 0.78, 11 nodes, delay 0/0.5/1.0 s"
axes:
  case: [oei]
  weight_lb: [14000]
  omega_min: [0.78]
  kappa_deg: {start: -85, stop: 85, count: 18}
  delay_s: [0.0, 0.5, 1.0]
  nodes: [11]
reference:
  V_c_kn: 0
  h_c_ft: auto
problem:
  delay_nodes: 4
