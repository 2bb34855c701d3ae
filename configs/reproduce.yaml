# The paper reproduced by `hv reproduce --out DIR`: every spec below is swept into DIR/stores/NAME.zarr
# (reusing what a store already holds), then one report over all of them is written to DIR.
#   Figs. 4-6: fig4_oei (the diagrams; the landings of Figs. 5/6 from its 14,000 lb characteristic points)
#   Figs. 7-9: fig7_aei (the diagrams; Figs. 8/9 from its 13,000 lb characteristic points)
#   Tables 2-4: table2_nodes, table3_delay, table4_parameters; Table 1 is trim, computed by the report
#   Sec. VIII: the studies below; the Monte Carlo band: monte_carlo
specs: [fig4_oei, fig7_aei, table2_nodes, table3_delay, table4_parameters, monte_carlo,
        sec8_delay, sec8_omega_min, sec8_constant_nacelle, sec8_rate_limits]

# The Section VIII studies drawn as figures: each curve is one diagram of one store (`at` picks it where the
# store has several). The paper's claims are quoted so that the report can be read against them.
studies:
  pilot_delay:
    title: "Pilot delay: OEI, 14,000 lb"
    paper: "assumed pilot delay times affect the size of a H-V diagram significantly"
    curves:
      - {label: "no delay", store: sec8_delay, at: {delay_s: 0.0}}
      - {label: "delay 0.5 s", store: sec8_delay, at: {delay_s: 0.5}}
      - {label: "delay 1.0 s", store: sec8_delay, at: {delay_s: 1.0}}
  omega_min:
    title: "Minimum rotor speed bound: OEI, 13,000 and 15,000 lb"
    paper: "as the lower bound on the rotor speed increases, the H-V diagram expands at all gross weights"
    curves:
      - {label: "13,000 lb, Ω̄_min 0.70", store: sec8_omega_min, at: {weight_lb: 13000, omega_min: 0.70}}
      - {label: "13,000 lb, Ω̄_min 0.78", store: sec8_omega_min, at: {weight_lb: 13000, omega_min: 0.78}}
      - {label: "13,000 lb, Ω̄_min 0.86", store: sec8_omega_min, at: {weight_lb: 13000, omega_min: 0.86}}
      - {label: "15,000 lb, Ω̄_min 0.70", store: sec8_omega_min, at: {weight_lb: 15000, omega_min: 0.70}}
      - {label: "15,000 lb, Ω̄_min 0.78", store: sec8_omega_min, at: {weight_lb: 15000, omega_min: 0.78}}
      - {label: "15,000 lb, Ω̄_min 0.86", store: sec8_omega_min, at: {weight_lb: 15000, omega_min: 0.86}}
  constant_nacelle:
    title: "Nacelle control: OEI, 14,000 lb"
    paper: "H-V diagrams determined with slower or constant nacelle angle control are somewhat larger"
    curves:
      - {label: "nacelle rate up to 7.5 deg/s (nominal)", store: fig4_oei, at: {weight_lb: 14000}}
      - {label: "constant optimized nacelle angle", store: sec8_constant_nacelle}
  rate_limits:
    title: "Control rate limits: OEI, 14,000 lb"
    paper: "a fairly significant difference is observed when increasing control rate limits by 10 times"
    curves:
      - {label: "nominal rate limits", store: fig4_oei, at: {weight_lb: 14000}}
      - {label: "rate limits x 10", store: sec8_rate_limits}

# The safe-VTOL weight (where the diagram shrinks to a point) by bisection on weight, run on the cluster beside
# the sweeps: OEI at the paper's Omega_min, and AEI, where the paper finds no safe VTOL weight at all.
safe_weight:
  range_lb: [11000, 15000]
  tolerance_lb: 25
  cases:
    - {case: oei, omega_min: 0.78}
    - {case: aei, omega_min: 0.6}
