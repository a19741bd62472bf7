# The study pipeline: sample -> simulate -> analyze -> report, for each study of `studies`
# below: the full study, the quick profile (the main job), the paper's studies, a design review
# and the rare-event verification (what each run costs: the README's table of studies).
#   dvc repro                      everything
#   dvc repro report@quick         the quick profile only
#   dvc repro report@design-review candidates, their envelopes and precision sampling
#   dvc exp run -S configs/study-quick.yaml:seed=1 report@quick   a parameter change, quick only
# Each stage's deps include its own code; params list only the keys the stage reads.
# The studies, each by its name (its data go to data/<name>/), its study file and the BHA files it
# reads (bha checks that they are deps of the stages that run it).
vars:
  - studies:
      full: {study: configs/study.yaml, bha: configs/bha.yaml}
      quick: {study: configs/study-quick.yaml, bha: configs/bha.yaml}
      reproduction: {study: configs/reproduction.yaml, bha: configs/bha.yaml}
      design-review: {study: configs/design-review.yaml, bha: configs/bha.yaml}
      rare-events: {study: configs/rare-events.yaml, bha: configs/bha.yaml}
stages:
  sample:
    foreach: ${studies}
    do:
      cmd: bha sample --study ${item.study}
      deps:
        - pipeline/__init__.py
        # the BHA files the study reads: its bha: and its candidates' (bha checks that they are here)
        - ${item.bha}
        - pipeline/stages/__init__.py
        - pipeline/stages/sample.py
        - pipeline/study
        - pipeline/store
        - pipeline/reference/__init__.py
        - pipeline/reference/data_dictionary.py
        - pipeline/reference/paper.py
        - pipeline/reference/quantities.py
        - pipeline/reference/vocabulary.py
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
    foreach: ${studies}
    do:
      cmd: bha simulate --study ${item.study}
      deps:
        - data/${key}/design.parquet
        - pipeline/__init__.py
        # the BHA files the study reads: its bha: and its candidates' (bha checks that they are here)
        - ${item.bha}
        - pipeline/stages/__init__.py
        - pipeline/stages/simulate.py
        - pipeline/execution/__init__.py
        - pipeline/execution/batches.py
        - pipeline/execution/cluster.py
        - pipeline/execution/forking.py
        - pipeline/execution/rare_events.py
        - pipeline/execution/subset.py
        - pipeline/execution/worker.py
        - pipeline/study
        - pipeline/store
        - pipeline/reference/__init__.py
        - pipeline/reference/data_dictionary.py
        - pipeline/reference/paper.py
        - pipeline/reference/quantities.py
        - pipeline/reference/vocabulary.py
        - pipeline/model
        # the sequential rules of a design review decide which realizations run
        - pipeline/analysis/__init__.py
        - pipeline/analysis/convergence.py
        - pipeline/analysis/intervals.py
        - pipeline/analysis/probabilities.py
        - pipeline/analysis/sobol.py
        - pipeline/analysis/envelope/__init__.py
        - pipeline/analysis/envelope/edges.py
        - pipeline/analysis/envelope/rate_curve.py
        - pipeline/analysis/envelope/rate_envelope.py
        - pipeline/analysis/envelope/search.py
        - pipeline/analysis/rates
        - pipeline/analysis/review/__init__.py
        - pipeline/analysis/review/sequential.py
        - pipeline/analysis/review/stopping_rule.py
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
    foreach: ${studies}
    do:
      cmd: bha analyze --study ${item.study}
      deps:
        - data/${key}/design.parquet
        - data/${key}/results
        - data/${key}/rare_events
        - pipeline/__init__.py
        # the BHA files the study reads: its bha: and its candidates' (bha checks that they are here)
        - ${item.bha}
        - pipeline/stages/__init__.py
        - pipeline/stages/analyze.py
        - pipeline/analysis
        - pipeline/study
        - pipeline/store
        - pipeline/reference/__init__.py
        - pipeline/reference/data_dictionary.py
        - pipeline/reference/paper.py
        - pipeline/reference/quantities.py
        - pipeline/reference/vocabulary.py
        # a review's worst members are replayed through the kernel, exactly as simulate ran them;
        # the analysis tables' groups run on every core (forking)
        - pipeline/execution/__init__.py
        - pipeline/execution/cluster.py
        - pipeline/execution/forking.py
        - pipeline/execution/replay.py
        - pipeline/execution/subset.py
        - pipeline/execution/worker.py
        - pipeline/model/__init__.py
        - pipeline/model/config_input.py
        - pipeline/model/continuation.py
        - pipeline/model/equations.py
        - pipeline/model/kernel
        - pipeline/model/params.py
        - pipeline/model/solver.py
      params:
        - ${item.study}:
            - analysis
            - operation
      outs:
        - data/${key}/analysis
        - data/${key}/plots:
            cache: false
      metrics:
        # every study's: dvc exp show, dvc metrics show and dvc metrics diff (--all: unchanged ones too)
        - data/${key}/metrics.json:
            cache: false
  report:
    foreach: ${studies}
    do:
      cmd: bha report --study ${item.study}
      deps:
        - data/${key}/design.parquet
        - data/${key}/analysis
        - data/${key}/results
        - data/${key}/trajectories
        - pipeline/__init__.py
        # the BHA files the study reads: its bha: and its candidates' (bha checks that they are here)
        - ${item.bha}
        - pipeline/stages/__init__.py
        - pipeline/stages/report.py
        - pipeline/report
        - pipeline/study/__init__.py
        - pipeline/study/load.py
        - pipeline/study/paths.py
        - pipeline/study/scheduler.py
        - pipeline/study/schema.py
        - pipeline/store
        - pipeline/reference/__init__.py
        - pipeline/reference/data_dictionary.py
        - pipeline/reference/paper.py
        - pipeline/reference/quantities.py
        - pipeline/reference/vocabulary.py
        # the report's figures are drawn on every core (forking)
        - pipeline/execution/__init__.py
        - pipeline/execution/forking.py
        - pipeline/analysis/__init__.py
        - pipeline/analysis/convergence.py
        - pipeline/analysis/intervals.py
        - pipeline/analysis/probabilities.py
        - pipeline/analysis/sobol.py
        - pipeline/analysis/summary.py
        - pipeline/analysis/envelope/__init__.py
        - pipeline/analysis/envelope/edges.py
        - pipeline/analysis/envelope/rate_curve.py
        - pipeline/analysis/envelope/rate_envelope.py
        - pipeline/analysis/envelope/search.py
        - pipeline/analysis/rates
        - pipeline/analysis/review
        - pipeline/model/__init__.py
        - pipeline/model/config_input.py
        - pipeline/model/equations.py
        - pipeline/model/kernel
        - pipeline/model/params.py
        - pipeline/model/solver.py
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
