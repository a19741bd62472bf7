"""Reports: figures and the self-contained HTML report of a study.

- ``figures``: one realization as the paper's Fig. 4 panels (``trajectory_panels``).
- ``study_figures``: the ensemble figures (probabilities with Wilson intervals, distributions per
  scenario, Sobol indices, convergence of the interval half-widths); one function per figure,
  DataFrame in, matplotlib Figure out, SI in the data and mm/rpm only on the axes.
- ``html``: ``render_report(study, tables, results, trajectories, out_path)`` fills
  ``template.html.j2`` and writes one HTML file, figures embedded as PNG data: URIs, CSS inline,
  no script and nothing fetched from the network, so it opens from disk.

The template is a non-Python file of this package: a non-editable install needs it listed as
package data (``[tool.setuptools.package-data] "pipeline.report" = ["*.j2"]``).
"""
