"""Reports: a pure view of a study's analysis tables, rendered as one self-contained HTML page.

- :mod:`.cells`: one cell's text, the HTML table, figures embedded as ``data:`` URIs;
- :mod:`.study_sections`, :mod:`.reproduction_sections`: one function per section of the page;
- :mod:`.figures` (one realization as the paper's Fig. 4 panels), :mod:`.study_figures`,
  :mod:`.reproduction_figures`: one function per figure, DataFrame in, matplotlib Figure out, SI
  in the data and mm/rpm/kN only on the axes;
- :mod:`.render`: the context of ``template.html.j2`` and the page as text.

The template is a non-Python file of this package: a non-editable install needs it listed as
package data (``[tool.setuptools.package-data] "pipeline.report" = ["*.j2"]``).
"""
