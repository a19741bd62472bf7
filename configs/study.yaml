# The full study: the paper's collision-frequency cases in air and mud, and a Sobol sensitivity
# study in air over the parameters of the paper's sections 3.2-4. `dvc repro` runs it; the
# report is reports/full.html, the data data/full/. Every number of it follows from `seed`.
name: full
seed: 20261213
bha: configs/bha.yaml            # Table 1 / Table 2 of the paper (air); mud via `medium: mud`

simulation:
  t_end: 120.0        # s: the paper's horizon; the first-contact curve in the report shows
                      # whether later contacts would still change P(contact)
  dt: 1.0e-4          # s: P(contact) of law bending is the same at 4e-4 .. 5e-5 (docs/model.md section 4);
                      # 1e-4 resolves an impact at 1 m/s in 23 steps per Hertz period
  burn_in: auto       # rates start where the run is found stationary; the *_after_burn_in window at 20 s
                      # (the start-up transient from rest: none touch the wall after 20 s in mud)
  max_penetration: 2.0e-3  # m: deeper is an integration failure (impact at 5.7 m/s), see docs/troubleshooting.md
  stepping: adaptive       # dt near the wall, up to max_step off it (configs/reproduction.yaml audits it)
  max_step: 5.0e-3         # s, see pipeline/model/params.py DEFAULT_MAX_STEP
  record_per_scenario: 1   # trajectories kept per scenario, drawn in the report
  record_every: 50         # steps between trajectory samples (5 ms: 40 per revolution at 45 rpm)

execution:
  chunk_size: 128     # realizations per task and Parquet part: 4 kernel blocks, ~2-4 s of work
  scheduler: null     # null: a dask LocalCluster on all cores; or tcp://host:8786
  workers: null

operation:
  exposure: 1.0       # h: P(event within one hour of drilling) beside each rate per hour

analysis:
  confidence: 0.95
  target_half_width: 0.05    # of every probability and Sobol index; the report says where met
  bootstrap: 1000            # SALib resamples for the Sobol confidence intervals
  max_failed_fraction: 0.01  # more diverged members than this fails the analysis
  sobol_quantities: [r_max, contact_time_fraction_after_burn_in, mean_whirl_speed, contacted_after_burn_in]

scenarios:
  # M = 400: the Wilson 95 % half-width is at most 1.96 sqrt(0.25/400) = 0.049 <= 0.05 at any p.
  replicates: 400
  cases:
    air-f0.2: {medium: air, set: {excitation.collision_frequency: 0.2}}
    air-f1:   {medium: air, set: {excitation.collision_frequency: 1.0}}
    air-f5:   {medium: air, set: {excitation.collision_frequency: 5.0}}
    mud-f0.2: {medium: mud, set: {excitation.collision_frequency: 0.2}}
    mud-f1:   {medium: mud, set: {excitation.collision_frequency: 1.0}}
    mud-f5:   {medium: mud, set: {excitation.collision_frequency: 5.0}}

# no paper-reproduction sweeps, grids or time-step audit in this study (configs/reproduction.yaml has them)
sweeps: {}
grids: {}
audit: null

sensitivity:
  # N = 512 base points x (D + 2) = 9 rows x R = 4 replicates = 18432 realizations. Indices of
  # E[Y|X] come from replicate means; R = 4 estimates the aleatory share E[Var(Y|X)]/Var(Y)
  # (the collision sequence's share of the variance). N = 512 brings the bootstrap 95 %
  # half-widths of the total indices to about 0.05 for the dominant parameters (the convergence
  # section of the report shows width against N).
  medium: air
  n: 512
  replicates: 4
  parameters:
    stabilizer.diameter:          {distribution: uniform, low: 0.306, high: 0.310}    # m, Fig. 6
    operation.rpm:                {distribution: uniform, low: 35.0, high: 70.0}      # rpm, Figs. 7, 10
    operation.weight_on_bit:      {distribution: uniform, low: 10000.0, high: 25000.0}  # N, Fig. 8
    collar.length:                {distribution: uniform, low: 12.0, high: 25.5}      # m, Figs. 9, 11
    collar.eccentricity:          {distribution: truncnormal, mean: 0.0127, sd: 0.003, low: 0.005, high: 0.02}  # m
    contact.friction_coefficient: {distribution: uniform, low: 0.1, high: 0.3}        # air 0.2, mud 0.1
    excitation.collision_frequency: {distribution: loguniform, low: 0.2, high: 5.0}   # Hz, Figs. 4-5

# no candidate designs or operating envelope (configs/design-review.yaml has them)
candidates: null
envelope: null
