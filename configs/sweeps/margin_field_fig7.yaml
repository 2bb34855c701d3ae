# The margin field of every diagram of the paper's Fig. 7 (all engines inoperative, 11,000-15,000 lb, Omega_min
# 0.6, 11 nodes): the second H-V method beside configs/sweeps/fig7_aei.yaml's rays. Each start's landing margin m
# (model/ocp/margin.py; m <= 0 safe), each speed column solved up in height, every start warm from the one below;
# the boundary of each diagram is the contour m = 0 (`hv boundary STORE`, and against the rays
# `hv boundary RAYS --compare STORE`; docs/margin.md, "The margin field").
name: margin_field_fig7
description: "margin fields of Fig. 7: AEI 11,000-15,000 lb, Omega_min 0.6, 11 nodes, 37 speeds 0-72 kn x 38 heights 2-1,000 ft"
axes:
  case: [aei]
  weight_lb: [11000, 12000, 13000, 14000, 15000]
  omega_min: [0.6]
  nodes: [11]
  # 2 kn steps: the rays' knees are 53.6-65.0 kn.
  speed_kn: {start: 0, stop: 72, count: 37}
  # 1 ft steps at the ground (the rays' low hovers are 3.3-3.9 ft), 10 ft about the knees (88-104 ft), 50 ft about
  # the high hovers (485-664 ft, and above 600 ft at 14,000 and 15,000 lb, where the rays' top is extrapolated).
  height_ft: [2, 3, 4, 5, 6, 8, 10, 13, 16, 20, 25, 30, 40, 50, 60, 70, 80, 90, 100, 110, 120, 135, 150, 175, 200,
              250, 300, 350, 400, 450, 500, 550, 600, 650, 700, 800, 900, 1000]
