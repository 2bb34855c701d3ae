# Published results the model is checked against (targets to compare with, never values to return).
# Carlson & Zhao, J. Aircraft 40(5) 2003, and the GTRS validation printouts (reference §2.6).

table1:
  source: "paper Table 1, steady level flight, nacelle 90 deg; W = 13,000 lb read from 2T = 13,870 lb at hover"
  weight_lb: 13000
  i_n_deg: 90
  tolerances: {theta_deg: 1.0, thrust_rel: 0.03, stick: 0.10, w_kn: 0.5}
  rows:
    - {speed_kn: 0.0, w_kn: 0.00, theta_deg: -3.44, thrust_total_lb: 13870, stick: -0.26}
    - {speed_kn: 10.0, w_kn: -0.51, theta_deg: -2.94, thrust_total_lb: 13470, stick: -0.25}
    - {speed_kn: 20.0, w_kn: -1.00, theta_deg: -2.87, thrust_total_lb: 13010, stick: -0.22}
    - {speed_kn: 40.0, w_kn: -2.22, theta_deg: -3.18, thrust_total_lb: 12510, stick: -0.16}

gtrs_trim:
  source: "CR-166537 helicopter-mode trim printouts, 13,000 lb, 589 rpm, c.g. SL 301.2 (reference §2.6)"
  weight_lb: 13000
  i_n_deg: 90
  rows:
    - {speed_kn: 40, theta_deg: -2.52, delta_e_deg: 1.27, rotor_z_lb: -12151, wing_z_lb: -719}
    - {speed_kn: 60, theta_deg: -5.69, delta_e_deg: 2.34, rotor_z_lb: -11814, wing_z_lb: -1036}
    - {speed_kn: 80, theta_deg: -9.35, delta_e_deg: 4.71, rotor_z_lb: -12277, wing_z_lb: -676}
    - {speed_kn: 100, theta_deg: -12.61, delta_e_deg: 10.13, rotor_z_lb: -13670, wing_z_lb: 368}

table2:
  source: "paper Table 2: OEI, W = 14,000 lb, kappa = 40 deg, V_c = 0, h_c = 40 ft, no delay"
  rows:
    - {nodes: 11, h0_ft: 72.9, V0_kn: 14.3}
    - {nodes: 16, h0_ft: 71.6, V0_kn: 13.7}
    - {nodes: 21, h0_ft: 70.9, V0_kn: 13.5}

table3:
  source: "paper Table 3: as Table 2 with 16 nodes, pilot delay varied"
  rows:
    - {delay_s: 0.0, h0_ft: 71.6, V0_kn: 13.7}
    - {delay_s: 0.5, h0_ft: 83.1, V0_kn: 18.8}
    - {delay_s: 1.0, h0_ft: 86.1, V0_kn: 20.2}
