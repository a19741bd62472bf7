# The paper's studies (sections 3-4, Figs. 4-11) as Monte Carlo studies, both restoring laws side
# by side, plus a regime map, an operating envelope and a time-step audit. The report is
# reports/reproduction.html. Both laws at one point share their collision sequences (common
# random numbers), so their difference is the law's, not the dice's.
name: reproduction
seed: 20261214
bha: configs/bha.yaml

simulation:
  t_end: 120.0        # s, the paper's horizon; the horizon figure shows P(first contact <= t)
  dt: 1.0e-4          # s, the step near the wall, justified by the audit below (law bending
                      # changes by less than its interval at dt/2)
  stepping: adaptive  # dt near the wall, up to max_step off it; the audit compares it with fixed dt
  max_step: 5.0e-3    # s, see pipeline/model/params.py DEFAULT_MAX_STEP
  burn_in: auto       # rates start where the run is found stationary; the *_after_burn_in window at 20 s
  max_penetration: 2.0e-3
  record_per_scenario: 0
  record_every: 50

execution:
  chunk_size: 128

operation:
  exposure: 1.0       # h: P(event within one hour of drilling) beside each rate per hour

analysis:
  confidence: 0.95
  target_half_width: 0.05
  bootstrap: 200
  # the paper law drives members into the wall (docs/model.md section 4), most often with a short
  # collar: up to 10 % (fixed dt) and 19 % (adaptive) of 48 at L = 10 m; the report lists them.
  # Law bending has none, so a failure there still stands out in the failures table.
  max_failed_fraction: 0.25

scenarios:
  # M = 400 for the paper's discrete studies (Figs. 4-9): the Wilson 95 % half-width is at most
  # 1.96 sqrt(0.25/400) = 0.049 at any P, so every yes/no statement is decided to +-0.05.
  replicates: 400
  cases: {}

# Each sweep and grid names the part of the paper it reproduces with its role (pipeline/reference/paper.py):
# the claims and the report find their data by role, whatever the group is called. The group
# names are part of each scenario's name, hence of its seed: renaming one draws new sequences.
sweeps:
  frequency:   {role: collision_frequency, axis: {parameter: excitation.collision_frequency, values: [0.2, 1.0, 5.0]}, media: [air, mud], laws: [bending, paper], record: 1}
  stabilizer:  {role: stabilizer_diameter, axis: {parameter: stabilizer.diameter, values: [0.306, 0.307, 0.308, 0.309, 0.310]}, laws: [bending, paper]}
  rpm:         {role: rotation_speed, axis: {parameter: operation.rpm, values: [35.0, 40.0, 45.0, 50.0]}, laws: [bending, paper]}
  wob:         {role: weight_on_bit, axis: {parameter: operation.weight_on_bit, values: [10000.0, 15000.0, 20000.0, 25000.0]}, laws: [bending, paper]}
  length:      {role: collar_length, axis: {parameter: collar.length, values: [12.0, 16.5, 21.0, 25.5]}, laws: [bending, paper]}
  # Figs. 10-11: 25 points each, M = 48: the crossing of P = 0.5 is fitted to all
  # 25 x 48 = 1200 realizations of a curve at once, so its interval is far narrower than one point's.
  rpm_sweep:   {role: rpm_critical, axis: {parameter: operation.rpm, linspace: [30.0, 90.0, 25]}, media: [air, mud], laws: [bending, paper], replicates: 48}
  length_sweep: {role: length_critical, axis: {parameter: collar.length, linspace: [10.0, 30.0, 25]}, media: [air, mud], laws: [bending, paper], replicates: 48}

grids:
  # 12 x 8 regime map in air, law bending, M = 48 per cell
  regime: {role: regime_map, x: {parameter: operation.rpm, linspace: [30.0, 85.0, 12]}, y: {parameter: operation.weight_on_bit, linspace: [5000.0, 40000.0, 8]}, replicates: 48}

audit:
  # fixed and adaptive stepping at dt and dt/2 with the same collision sequences: the base case,
  # frequent collisions, a collar rolling on the wall, a short and a long collar
  cases:
    base:        {medium: air}
    f-5:         {medium: air, set: {excitation.collision_frequency: 5.0}}
    rpm-50:      {medium: air, set: {operation.rpm: 50.0}}
    length-12.5: {medium: air, set: {collar.length: 12.5}}
    length-25:   {medium: air, set: {collar.length: 25.5}}
  dt_factors: [1.0, 0.5]
  steppings: [fixed, adaptive]
  laws: [bending, paper]
  replicates: 48

sensitivity: null     # the Sobol study is configs/study.yaml's

# no candidate designs or operating envelope (configs/design-review.yaml has them)
candidates: null
envelope: null
