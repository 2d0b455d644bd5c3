# Second paper (Whitlock): the typical car of its Table 1 with the force-controlled (eq. 5), nominal
# semi-active and active skyhook laws, Ba from 0 to 4 Bp, on a Redfield-Karnopp random-slope road at
# 17.78 m/s (40 mi/h = 64.008 km/h). The paper gives no roughness; ISO 8608 class C is assumed.
name: whitlock_semiactive
vehicle: {mc: 267, mw: 36.6, cw: 187000, dw: 0, c_phys: 18400, d_phys: 1398, f_cut: 5.0}
road: {kind: redfield_karnopp, iso_class: C, speed_kmh: 64.008, seed: 1, f_flat: 30.0}
simulation: {method: rk4, dt: 0.001, duration: 65, t_settle: 5}
models:
  - kind: sa_force
    grid: {Ba_ratio: {start: 0.0, stop: 4.0, step: 0.25}}
  - kind: sa_nominal
    grid: {Ba_ratio: {start: 0.0, stop: 4.0, step: 0.25}}
  - kind: skyhook_active
    grid: {Ba_ratio: {start: 0.0, stop: 4.0, step: 0.25}}
execution: {jobs: 2, backend: threads}
output: ../results/whitlock_semiactive.parquet
