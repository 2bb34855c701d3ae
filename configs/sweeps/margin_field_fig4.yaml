# The margin field of every diagram of the paper's Fig. 4 (one engine inoperative, 12,000-15,000 lb, Omega_min
# 0.78, 11 nodes): the second H-V method beside configs/sweeps/fig4_oei.yaml's rays. Each start's landing margin m
# (model/ocp/margin.py; m <= 0 safe), each speed column solved up in height, every start warm from the one below;
# the boundary of each diagram is the contour m = 0 (`hv boundary STORE`, and against the rays
# `hv boundary RAYS --compare STORE`; docs/margin.md, "The margin field").
name: margin_field_fig4
description: "margin fields of Fig. 4: OEI 12,000-15,000 lb, Omega_min 0.78, 11 nodes, 41 speeds 0-40 kn x 37 heights 2-260 ft"
axes:
  case: [oei]
  weight_lb: [12000, 13000, 14000, 15000]
  omega_min: [0.78]
  nodes: [11]
  # 1 kn steps: the 12,000 lb diagram's knee is 0.8 kn, 15,000 lb's 23.3 kn.
  speed_kn: {start: 0, stop: 40, count: 41}
  # The heights of margin_field_oei.yaml (14,000 lb) and more where the other weights' hovers lie: 12,000 lb's
  # unsafe hover is 24.3-35.6 ft (2-3 ft steps there), 13,000 lb's 13.3-96.3 ft, 15,000 lb's 7.4-204.4 ft
  # (10 ft steps 190-210).
  height_ft: [2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30, 33, 36, 40, 46, 52, 60, 70, 80, 90, 100,
              110, 120, 130, 140, 150, 160, 175, 190, 200, 210, 230, 260]
