"""Unit conversions used at the edges (inputs and reports); the model itself works in ft, s, lb, rad."""

import math

KN_TO_FT_S = 6076.12 / 3600.0  # one knot in ft/s
FT_S_TO_KN = 1.0 / KN_TO_FT_S
DEG = math.pi / 180.0
HP_TO_FT_LB_S = 550.0
