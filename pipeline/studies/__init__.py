"""Studies built on solves: Tables 2-3, the safe-VTOL weight, the WAT limit, calibration, reproduce."""
