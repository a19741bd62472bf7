# A tiny paper-reproduction study for the pipeline tests: every kind of generated scenario
# (sweeps, a grid, the time-step audit), a few seconds of simulated time.
name: tinyrepro
seed: 11
bha: configs/bha.yaml
simulation: {t_end: 3.0, dt: 1.0e-4, burn_in: 1.0, max_penetration: 2.0e-3, record_per_scenario: 0, record_every: 100}
execution: {chunk_size: 32, scheduler: synchronous}
operation:
  exposure: 1.0

analysis: {confidence: 0.95, target_half_width: 0.05, bootstrap: 20, max_failed_fraction: 0.5}
scenarios: {replicates: 6, cases: {}}
sweeps:
  frequency: {role: collision_frequency, axis: {parameter: excitation.collision_frequency, values: [0.2, 5.0]}, media: [air, mud], laws: [bending, paper], record: 1}
  rpm_sweep: {role: rpm_critical, axis: {parameter: operation.rpm, linspace: [35.0, 70.0, 4]}, media: [air], laws: [bending, paper]}
grids:
  regime: {role: regime_map, x: {parameter: operation.rpm, values: [40.0, 60.0]}, y: {parameter: operation.weight_on_bit, values: [10000.0, 25000.0]}}
audit:
  cases: {base: {medium: air}}
  dt_factors: [1.0, 0.5]
  laws: [bending, paper]
sensitivity: null

# no candidate designs or operating envelope (configs/design-review.yaml has them)
candidates: null
envelope: null
