# First paper (Pletschen, Spirk, Lohmann), Sect. 3.4 / Fig. 4: conflict diagrams of the standard and
# the frequency-selective reference models. White road velocity for "a highway of medium quality
# travelled at 180 km/h": ISO 8608 class B (the paper gives no class; B is "good/medium", see
# docs/model.md). Ranges as in the paper: 0.8 <= fc, fc_low <= 1.6 Hz, 0.18 <= Dc, Dc_low <= 0.7,
# 0 <= Dc_high <= 0.7. 126 + 1890 + 1890 = 3906 points, 100 s of road each after 5 s settling.
name: paper_fig4
vehicle: {mc: 500, mw: 70, cw: 250000, dw: 0, fc_phys: 1.1, Dc_phys: 0.21, f_cut: 5.0}
road: {kind: white_velocity, iso_class: B, speed_kmh: 180, seed: 1}
simulation: {method: rk4, dt: 0.001, duration: 105, t_settle: 5}
models:
  - kind: standard
    grid: {fc: {start: 0.8, stop: 1.6, step: 0.1}, Dc: {start: 0.18, stop: 0.70, num: 14}}
  - kind: type1
    grid: {fc_low: {start: 0.8, stop: 1.6, step: 0.1}, Dc_low: {start: 0.18, stop: 0.70, num: 14},
           Dc_high: {start: 0.0, stop: 0.7, step: 0.05}}
  - kind: type2
    grid: {fc_low: {start: 0.8, stop: 1.6, step: 0.1}, Dc_low: {start: 0.18, stop: 0.70, num: 14},
           Dc_high: {start: 0.0, stop: 0.7, step: 0.05}}
execution: {jobs: 2, backend: threads}
output: ../results/paper_fig4.parquet
