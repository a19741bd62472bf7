# A design review: the paper's BHA (configs/bha.yaml) as the baseline against three candidates, a
# 309 and a 310 mm stabilizer and a 19 m span, on the same collision sequences (common random numbers).
# Its answers are rates per hour of drilling (onsets of wall contact and of sustained backward whirl,
# P(contact within one hour)) read where the hazard has settled, from rate members that run 1600 s
# or longer; then each candidate's severity curve over 30-60 rpm at 1 rpm, the edges where its rate
# crosses the target (with 95 % intervals) and the safe ranges between them at 10, 20 and 30 kN; the
# window probabilities of ten-minute runs stay for reference. The report is
# reports/design-review.html (`dvc repro report@design-review`); docs/guide/design-review.md says how
# to make one for another BHA.
name: design-review
seed: 20261215
bha: configs/bha.yaml

simulation:
  t_end: 600.0        # s: the full runs of the cases (the window comparisons, medians and worst
                      # members of the report), ten minutes each
  dt: 1.0e-4          # s, the step near the wall (configs/reproduction.yaml audits it)
  burn_in: auto       # the full runs' rates start where the stationarity tests find them stationary;
                      # the window of the *_after_burn_in columns starts at 20 s
  sub_windows: 6      # 100 s sub-windows: the rate tests compare them. At 45 rpm and f = 1 Hz the
                      # contact hazard beats with the 4 s period of 1 Hz - 0.75 Hz, so a sub-window
                      # must hold many beats or the beat reads as a trend
  # the rate members (the envelope's speeds, the cases' rate members) run to 1600 s: their rates
  # are read over [800, 1600] s and checked against [400, 800] s; while the two disagree, twice
  # the members, then twice the horizon, up to 6400 s (64 sub-windows; their members run again);
  # where most members touch before the late half, the same members are read at 800 or 400 s
  # (pipeline/analysis/rates/settled.py). Near the edges the hazard rises for 600-800 s after the
  # start-up, and at some speeds for an hour (docs/guide/rates.md)
  rate_horizon: 1600.0
  min_rate_horizon: 400.0
  max_rate_horizon: 6400.0
  max_penetration: 2.0e-3
  stepping: adaptive
  max_step: 5.0e-3
  record_per_scenario: 0
  record_every: 50

execution:
  chunk_size: 128

analysis:
  confidence: 0.95
  target_half_width: 0.02   # of the window probabilities in the convergence table (for reference)
  bootstrap: 200
  # the paper's BHA in air: law bending, no member failed in the full study
  max_failed_fraction: 0.01

operation:
  exposure: 1.0       # h: P(event within one hour of drilling at a point) beside each rate

candidates:
  # overrides nest (set: {stabilizer: {diameter: ...}}) so that dvc exp run -S reaches them:
  #   dvc exp run -S 'configs/design-review.yaml:candidates.designs.stabilizer-309.set.stabilizer.diameter=0.3095'
  baseline: paper-bha
  designs:
    paper-bha: {}                                    # Table 1/2: D_s = 308 mm, L = 21 m
    stabilizer-309: {set: {stabilizer: {diameter: 0.309}}}  # 1 mm more stabilizer: a close pair
    stabilizer-310: {set: {stabilizer: {diameter: 0.310}}}  # 2 mm more stabilizer, 0.6 mm radial clearance
    span-19: {set: {collar: {length: 19.0}}}          # stabilizers 2 m closer

scenarios:
  replicates: 64      # full runs of 600 s per candidate and case: the window comparisons (for reference)
  # the verdicts' rates: rate members (they stop at their first sustained backward whirl, after a
  # contact) in batches of 64 until the exact 95 % interval of the contact onset rate is within
  # +-25 % of the rate (about 61 onsets), at most 256 per candidate and case, at a horizon where
  # both onset rates have settled: a case without a contact stops at 256, its rate below about
  # 0.07 per hour (57 member-hours)
  precision: {relative_half_width: 0.25, rate_events: [contact], max_replicates: 256, batch: 64}
  cases:
    operating-point: {medium: air}                   # 45 rpm, 20 kN, f = 1 Hz (the BHA file's)
    rpm-48: {medium: air, set: {operation: {rpm: 48.0}}}  # 3 rpm faster
    mud:             {medium: mud}

envelope:
  medium: air
  # the severity curve: every lattice speed's first-contact rate per hour where its hazard has
  # settled, the edges where it crosses one first contact per hour of drilling, each with its
  # interval, and the safe ranges and unsafe bands between them (no assumption that risk rises with
  # rpm). A speed without contacts is safe once its exact upper bound is below 1/h (Bonferroni over
  # the four looks): 32 members of 1600 s (7 member-hours)
  target: {event: contact, rate_per_hour: 1.0}
  rpm: {low: 30.0, high: 60.0, resolution: 1.0}
  weight_on_bit: [10000.0, 20000.0, 30000.0]
  batch: 16           # members per first look at a speed
  max_replicates: 64  # four first looks; a speed still straddling the target there is undecided
  edge_resolution: 0.5     # rpm: the speeds beside an edge get twice their members until its interval is +-0.5 rpm
  edge_max_replicates: 256 # members a speed may take for its edge
  rates_only: true    # a member stops at its first contact after the burn-in: the speed's rate needs no more
  operating_point: {rpm: 45.0, weight_on_bit: 20000.0}

sweeps: {}
grids: {}
audit: null
sensitivity: null
