# The margin field of the paper's Fig. 4 diagram at 14,000 lb: one engine inoperative, Omega_min 0.78, 11 nodes,
# a 40 x 30 grid of fixed starts (level flight at the failure), speed 0-40 kn, height 2-260 ft (denser near
# the ground). Each start's landing margin m (model/ocp/margin.py; m <= 0 safe), each speed column solved up in
# height, every start warm from the one below. The H-V boundary is the contour m = 0 (`hv boundary STORE`): a
# second method, independent of the rays and of the reference search (docs/margin.md, "The margin field").
name: margin_field_oei
description: "margin field, OEI 14,000 lb, Omega_min 0.78, 11 nodes, 40 speeds 0-40 kn x 30 heights 2-260 ft"
axes:
  case: [oei]
  weight_lb: [14000]
  omega_min: [0.78]
  nodes: [11]
  speed_kn: {start: 0, stop: 40, count: 40}
  # 30 heights, denser near the ground: the contour is linear between starts, and m(0, h) bends most near the
  # low hover (9.4 ft); 2 ft steps there, 10 ft around the high hover (151 ft), 5-6 ft around the knee (38 ft).
  height_ft: [2, 4, 6, 8, 10, 12, 15, 18, 22, 26, 30, 35, 40, 46, 52, 60, 70, 80, 90, 100, 110, 120, 130, 140, 150,
              160, 175, 195, 225, 260]
