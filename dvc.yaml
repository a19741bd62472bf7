# The study pipeline: sample -> simulate -> analyze -> report, for the full study
# (configs/study.yaml), the quick profile (configs/study-quick.yaml), the paper's studies
# (configs/reproduction.yaml), a design review (configs/design-review.yaml) and the rare-event
# verification (configs/rare-events.yaml).
#   dvc repro                      everything (the full and reproduction studies take minutes,
#                                  see README)
#   dvc repro report@quick         the quick profile only (about two minutes)
#   dvc repro report@reproduction  the paper's studies as Monte Carlo studies
#   dvc repro report@design-review candidates, their envelopes and precision sampling (~1.5 min)
#   dvc repro report@rare-events   subset simulation beside brute force (~2 min)
#   dvc exp run -S configs/study-quick.yaml:seed=1 report@quick   a parameter change, quick only
# Each stage's deps include its own code; params list only the keys the stage reads.
stages:
  sample:
    foreach:
      full: {study: configs/study.yaml, bha: configs/bha.yaml}
      quick: {study: configs/study-quick.yaml, bha: configs/bha.yaml}
      reproduction: {study: configs/reproduction.yaml, bha: configs/bha.yaml}
      design-review: {study: configs/design-review.yaml, bha: configs/bha.yaml}
      rare-events: {study: configs/rare-events.yaml, bha: configs/bha.yaml}
    do:
      cmd: bha sample --study ${item.study}
      deps:
        - pipeline/__init__.py
        - pipeline/provenance.py
        # the BHA files the study reads: its bha: and its candidates' (bha checks that they are here)
        - ${item.bha}
        - pipeline/stages/__init__.py
        - pipeline/stages/sample.py
        - pipeline/sampling.py
        - pipeline/study
        - pipeline/paper.py
        - pipeline/vocabulary.py
        - pipeline/store
        - pipeline/data_dictionary.py
        - pipeline/model/__init__.py
        - pipeline/model/config_input.py
        - pipeline/model/equations.py
        - pipeline/model/kernel
        - pipeline/model/params.py
        - pipeline/model/solver.py
      params:
        - ${item.study}:
            - seed
            - bha
            - simulation
            - scenarios
            - sweeps
            - grids
            - audit
            - sensitivity
            - candidates
            - envelope
      outs:
        - data/${key}/design.parquet
  simulate:
    foreach:
      full: {study: configs/study.yaml, bha: configs/bha.yaml}
      quick: {study: configs/study-quick.yaml, bha: configs/bha.yaml}
      reproduction: {study: configs/reproduction.yaml, bha: configs/bha.yaml}
      design-review: {study: configs/design-review.yaml, bha: configs/bha.yaml}
      rare-events: {study: configs/rare-events.yaml, bha: configs/bha.yaml}
    do:
      cmd: bha simulate --study ${item.study}
      deps:
        - data/${key}/design.parquet
        - pipeline/__init__.py
        - pipeline/provenance.py
        - pipeline/forking.py  # the sequential plan's module imports it (analyze and report decide on every core)
        # the BHA files the study reads: its bha: and its candidates' (bha checks that they are here)
        - ${item.bha}
        - pipeline/stages/__init__.py
        - pipeline/stages/simulate.py
        - pipeline/batches.py
        - pipeline/worker.py
        - pipeline/rare.py
        - pipeline/cluster.py
        - pipeline/store
        - pipeline/data_dictionary.py
        - pipeline/sampling.py
        - pipeline/study
        - pipeline/paper.py
        - pipeline/vocabulary.py
        - pipeline/model
        # the sequential rules of a design review decide which realizations run
        - pipeline/analysis/__init__.py
        - pipeline/analysis/convergence.py
        - pipeline/analysis/envelope_search.py
        - pipeline/analysis/hazard.py
        - pipeline/analysis/paired.py
        - pipeline/analysis/probabilities.py
        - pipeline/analysis/rate_curve.py
        - pipeline/analysis/rate_precision.py
        - pipeline/analysis/rates.py
        - pipeline/analysis/sequential.py
        - pipeline/analysis/sobol.py
        - pipeline/analysis/subset.py
      params:
        - ${item.study}:
            - simulation
      outs:
        # persist: a rerun reuses every realization the parts hold; the store checks them
        # against the design
        - data/${key}/results:
            persist: true
        - data/${key}/trajectories:
            persist: true
        - data/${key}/rare_events:
            persist: true
  analyze:
    foreach:
      full: {study: configs/study.yaml, bha: configs/bha.yaml}
      quick: {study: configs/study-quick.yaml, bha: configs/bha.yaml}
      reproduction: {study: configs/reproduction.yaml, bha: configs/bha.yaml}
      design-review: {study: configs/design-review.yaml, bha: configs/bha.yaml}
      rare-events: {study: configs/rare-events.yaml, bha: configs/bha.yaml}
    do:
      cmd: bha analyze --study ${item.study}
      deps:
        - data/${key}/design.parquet
        - data/${key}/results
        - data/${key}/rare_events
        - pipeline/__init__.py
        - pipeline/provenance.py
        - pipeline/forking.py
        # the BHA files the study reads: its bha: and its candidates' (bha checks that they are here)
        - ${item.bha}
        - pipeline/stages/__init__.py
        - pipeline/stages/analyze.py
        - pipeline/store
        - pipeline/data_dictionary.py
        - pipeline/analysis
        # a review's worst members are replayed through the kernel, exactly as simulate ran them
        - pipeline/model/__init__.py
        - pipeline/model/config_input.py
        - pipeline/model/continuation.py
        - pipeline/model/equations.py
        - pipeline/model/kernel
        - pipeline/model/params.py
        - pipeline/model/solver.py
        - pipeline/replay.py
        - pipeline/cli_output.py
        - pipeline/worker.py
        - pipeline/cluster.py
        - pipeline/sampling.py
        - pipeline/study
        - pipeline/paper.py
        - pipeline/vocabulary.py
      params:
        - ${item.study}:
            - analysis
            - operation
      outs:
        - data/${key}/analysis
        - data/${key}/metrics.json:
            cache: false
        - data/${key}/plots:
            cache: false
  report:
    foreach:
      full: {study: configs/study.yaml, bha: configs/bha.yaml}
      quick: {study: configs/study-quick.yaml, bha: configs/bha.yaml}
      reproduction: {study: configs/reproduction.yaml, bha: configs/bha.yaml}
      design-review: {study: configs/design-review.yaml, bha: configs/bha.yaml}
      rare-events: {study: configs/rare-events.yaml, bha: configs/bha.yaml}
    do:
      cmd: bha report --study ${item.study}
      deps:
        - data/${key}/design.parquet
        - data/${key}/analysis
        - data/${key}/results
        - data/${key}/trajectories
        - pipeline/__init__.py
        - pipeline/provenance.py
        - pipeline/forking.py
        # the BHA files the study reads: its bha: and its candidates' (bha checks that they are here)
        - ${item.bha}
        - pipeline/stages/__init__.py
        - pipeline/stages/report.py
        - pipeline/store
        - pipeline/data_dictionary.py
        - pipeline/report
        - pipeline/analysis/__init__.py
        - pipeline/analysis/convergence.py
        - pipeline/analysis/design_review.py
        - pipeline/analysis/envelope_search.py
        - pipeline/analysis/hazard.py
        - pipeline/analysis/paired.py
        - pipeline/analysis/rate_curve.py
        - pipeline/analysis/rate_precision.py
        - pipeline/analysis/rates.py
        - pipeline/analysis/sequential.py
        - pipeline/analysis/probabilities.py
        - pipeline/analysis/sobol.py
        - pipeline/analysis/summary.py
        - pipeline/model/__init__.py
        - pipeline/model/config_input.py
        - pipeline/model/equations.py
        - pipeline/model/kernel
        - pipeline/model/params.py
        - pipeline/model/solver.py
        - pipeline/study
        - pipeline/paper.py
        - pipeline/vocabulary.py
      outs:
        # in DVC's cache: dvc checkout and dvc exp apply bring back the report of the analysis
        # they bring back (a report outside the cache would stay as the last run left it)
        - reports/${key}.html

metrics:
  # every study's: dvc exp show, dvc metrics show and dvc metrics diff (--all: unchanged ones too)
  - data/full/metrics.json
  - data/quick/metrics.json
  - data/reproduction/metrics.json
  - data/design-review/metrics.json
  - data/rare-events/metrics.json

plots:
  # one line per scenario (template .dvc/plots/convergence.json), log-log; the Sobol bars carry
  # their bootstrap intervals (.dvc/plots/sobol.json)
  - P(contact after burn-in), 95 % half-width against M, quick:
      template: convergence
      x: sample_size
      x_label: realizations per scenario M
      y:
        data/quick/plots/convergence_probability.csv: half_width
      y_label: 95 % Wilson half-width
  - P(contact after burn-in), 95 % half-width against M, full:
      template: convergence
      x: sample_size
      x_label: realizations per scenario M
      y:
        data/full/plots/convergence_probability.csv: half_width
      y_label: 95 % Wilson half-width
  - Sobol total indices, full:
      template: sobol
      x: ST
      x_label: total Sobol index ST, with its bootstrap half-width
      y:
        data/full/plots/sobol.csv: label
  - Sobol total indices, quick:
      template: sobol
      x: ST
      x_label: total Sobol index ST, with its bootstrap half-width
      y:
        data/quick/plots/sobol.csv: label
  # the design review: each candidate's first-contact rate over the rpm lattice at every weight
  # on bit (.dvc/plots/rate_curve.json), and each candidate's rate over the baseline's, case by
  # case, with its exact interval (.dvc/plots/interval.json)
  - First-contact rate per hour against rpm, design review:
      template: rate_curve
      x: rpm
      x_label: rotation speed (rpm)
      y:
        data/design-review/plots/rate_curve.csv: rate_per_hour
      y_label: first wall contacts per hour of drilling
  - First-contact rate per hour of each candidate and case with its 95 % interval, design review:
      template: interval
      x: estimate
      x_label: first wall contacts per hour of drilling (exact Poisson interval)
      y:
        data/design-review/plots/rates.csv: label
  - Rate ratio candidate / baseline with its 95 % interval, design review:
      template: interval
      x: estimate
      x_label: first-contact rate, candidate over baseline (below 1 is safer)
      y:
        data/design-review/plots/rate_ratio.csv: label
  - Subset-simulation estimates with their 95 % intervals, rare events:
      template: interval_log
      x: estimate
      x_label: P(contact after burn-in), subset simulation (log scale)
      y:
        data/rare-events/plots/rare_events.csv: label
