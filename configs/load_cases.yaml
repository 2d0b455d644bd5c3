# Scenario study: the first paper's car empty, nominal and loaded (body mass 400 / 500 / 600 kg) at
# 50, 100 and 180 km/h on ISO 8608 class B and C roads: 3 x 3 x 2 = 18 scenarios, each on its own
# white road velocity. Standard and Type 2 on a reduced Fig. 4 grid (72 + 576 points), exact path:
# 18 x 648 = 11 664 points. The models' frequencies refer to each scenario's own body mass (the
# emulated spring rates follow the load); the passive spring and damper follow fc_phys, Dc_phys.
name: load_cases
vehicle: {mc: 500, mw: 70, cw: 250000, dw: 0, fc_phys: 1.1, Dc_phys: 0.21, f_cut: 5.0}
road: {kind: white_velocity, iso_class: B, speed_kmh: 180, seed: 1}
simulation: {method: exact, dt: 0.001, duration: 105, t_settle: 5}
models:
  - kind: standard
    grid: {fc: {start: 0.8, stop: 1.6, step: 0.1}, Dc: {start: 0.18, stop: 0.70, num: 8}}
  - kind: type2
    grid: {fc_low: {start: 0.8, stop: 1.6, step: 0.1}, Dc_low: {start: 0.18, stop: 0.70, num: 8},
           Dc_high: {start: 0.0, stop: 0.7, step: 0.1}}
scenarios:
  vehicle.mc: [400, 500, 600]
  road.speed_kmh: [50, 100, 180]
  road.iso_class: [B, C]
execution: {jobs: 2, backend: threads}
output: ../results/load_cases.parquet
