# The study pipeline: sample -> simulate -> analyze -> report, for the full study
# (configs/study.yaml) and the quick profile (configs/study-quick.yaml).
#   dvc repro                      everything (the full and reproduction studies take minutes,
#                                  see README)
#   dvc repro report@quick         the quick profile only (about two minutes)
#   dvc repro report@reproduction  the paper's studies as Monte Carlo studies
#   dvc exp run -S configs/study.yaml:simulation.t_end=60   a parameter change
# Each stage's deps include its own code; params list only the keys the stage reads.
stages:
  sample:
    foreach:
      full: {study: configs/study.yaml}
      quick: {study: configs/study-quick.yaml}
      reproduction: {study: configs/reproduction.yaml}
    do:
      cmd: bha sample --study ${item.study}
      deps:
        - configs/bha.yaml
        - pipeline/__init__.py
        - pipeline/stages/__init__.py
        - pipeline/stages/sample.py
        - pipeline/sampling.py
        - pipeline/study
        - pipeline/paper.py
        - pipeline/store
        - pipeline/model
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
      outs:
        - data/${key}/design.parquet
  simulate:
    foreach:
      full: {study: configs/study.yaml}
      quick: {study: configs/study-quick.yaml}
      reproduction: {study: configs/reproduction.yaml}
    do:
      cmd: bha simulate --study ${item.study} --no-progress
      deps:
        - data/${key}/design.parquet
        - pipeline/__init__.py
        - pipeline/stages/__init__.py
        - pipeline/stages/simulate.py
        - pipeline/store
        - pipeline/sampling.py
        - pipeline/study
        - pipeline/paper.py
        - pipeline/model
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
  analyze:
    foreach:
      full: {study: configs/study.yaml}
      quick: {study: configs/study-quick.yaml}
      reproduction: {study: configs/reproduction.yaml}
    do:
      cmd: bha analyze --study ${item.study}
      deps:
        - data/${key}/design.parquet
        - data/${key}/results
        - pipeline/__init__.py
        - pipeline/stages/__init__.py
        - pipeline/stages/analyze.py
        - pipeline/store
        - pipeline/analysis
        - pipeline/model
        - pipeline/study
        - pipeline/paper.py
        - pipeline/vocabulary.py
      params:
        - ${item.study}:
            - analysis
      outs:
        - data/${key}/analysis
        - data/${key}/metrics.json:
            cache: false
        - data/${key}/plots:
            cache: false
  report:
    foreach:
      full: {study: configs/study.yaml}
      quick: {study: configs/study-quick.yaml}
      reproduction: {study: configs/reproduction.yaml}
    do:
      cmd: bha report --study ${item.study}
      deps:
        - data/${key}/design.parquet
        - data/${key}/analysis
        - data/${key}/results
        - data/${key}/trajectories
        - pipeline/__init__.py
        - pipeline/stages/__init__.py
        - pipeline/stages/report.py
        - pipeline/store
        - pipeline/report
        - pipeline/analysis/__init__.py
        - pipeline/analysis/convergence.py
        - pipeline/analysis/probabilities.py
        - pipeline/analysis/sobol.py
        - pipeline/analysis/summary.py
        - pipeline/model
        - pipeline/study
        - pipeline/paper.py
        - pipeline/vocabulary.py
      outs:
        - reports/${key}.html:
            cache: false

metrics:
  - data/full/metrics.json
  - data/quick/metrics.json
  - data/reproduction/metrics.json

plots:
  - P(contact) convergence, quick:
      template: linear
      x: sample_size
      y:
        data/quick/plots/convergence_probability.csv: half_width
  - P(contact) convergence, full:
      template: linear
      x: sample_size
      y:
        data/full/plots/convergence_probability.csv: half_width
  - Sobol total indices, full:
      template: bar_horizontal
      x: ST
      y:
        data/full/plots/sobol.csv: label
  - Sobol total indices, quick:
      template: bar_horizontal
      x: ST
      y:
        data/quick/plots/sobol.csv: label
