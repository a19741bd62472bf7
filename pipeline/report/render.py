"""The HTML report of a study: one self-contained page a reviewer opens from disk.

Every figure is an SVG (lines, bars) or a PNG (many points) embedded as a ``data:`` URI, the CSS is inline, there is no JavaScript and
no link, font or image from the network: the page opens with no server and no network. The page
is the Jinja2 template ``template.html.j2`` next to this module, filled by :func:`build_context`
from the sections of :mod:`.study_sections` and :mod:`.reproduction_sections`; every number in it
comes from an analysis table (:mod:`pipeline.analysis.study_tables`). :func:`render_report`
returns the page as text; the report stage writes it through the store.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import jinja2
import pandas as pd
import yaml

from ..reference.quantities import in_mm
from . import study_sections as sections
from .cells import drawing_in_parallel, plain, table
from .decision_sections import decision_section
from .reproduction_sections import reproduction_section
from .rare_sections import rare_section
from .rate_sections import rate_section
from .review_sections import review_section

TEMPLATE_NAME = "template.html.j2"

#: The provenance keys written as ``<meta name="bha:...">`` tags, for tools to read.
PROVENANCE_META = ("design_hash", "results_hash", "analysis_digest", "study_hash", "commit", "version", "generated")


def provenance_line(provenance: Mapping[str, Any]) -> str:
    """The header line: when, by which version and commit, from which study, design and analysis."""
    bits = []
    if provenance.get("generated"):
        bits.append(f"generated {provenance['generated']}")
    if provenance.get("version"):
        bits.append(f"bha {provenance['version']}")
    if provenance.get("commit"):
        bits.append(f"commit {provenance['commit']}")
    for key, word in (("study_hash", "study"), ("design_hash", "design"), ("analysis_digest", "analysis")):
        if provenance.get(key):
            bits.append(f"{word} {provenance[key]}")
    return " \u00b7 ".join(bits)


def build_context(study: Mapping[str, Any], tables: Mapping[str, pd.DataFrame], results: pd.DataFrame,
                  trajectories: pd.DataFrame) -> dict[str, Any]:
    """Everything the template needs, figures already embedded (and closed).

    Parameters
    ----------
    study : the study configuration as a plain dict (shown as YAML), with ``provenance`` (the
        digests the report was made from) when the stage knows them.
    tables : the analysis tables by name, as :func:`pipeline.analysis.study_tables.analyze_tables`
        makes them (``settings``, ``failures``, ``scenarios``, ``probabilities``, ...), plus
        ``run`` (the simulate runs' timings) when known.
    results : one row per realization (the members the distribution figure draws).
    trajectories : the recorded members (long table), at most six drawn.
    """
    tables = dict(tables or {})
    results = results if results is not None else pd.DataFrame()
    trajectories = trajectories if trajectories is not None else pd.DataFrame()
    settings = sections.settings_of(tables)
    scenarios = sections.shown_scenarios(tables)
    config = {k: v for k, v in study.items() if k != "provenance"}
    provenance = dict(study.get("provenance") or {})
    conclusions = table(tables, "conclusions")
    reproduction = reproduction_section(tables)
    return {
        "title": f"BHA vibration-collision study: {study.get('name', 'unnamed study')}",
        "provenance": {k: v for k, v in provenance.items() if k in PROVENANCE_META},
        "provenance_line": provenance_line(provenance),
        "regenerate": provenance.get("command", ""),
        "conclusions": [] if conclusions is None else conclusions.to_dict("records"),
        "decision": decision_section(tables),
        "summary": sections.summary_section(study, tables, scenarios),
        "config_yaml": yaml.safe_dump(plain(config), sort_keys=False, default_flow_style=False, allow_unicode=True),
        "clearance_mm": in_mm(float(settings.get("collar_clearance", float("nan")))),
        "probabilities": sections.probabilities_section(tables, scenarios),
        "distributions": sections.distributions_section(tables, results, scenarios),
        "sensitivity": sections.sensitivity_section(tables),
        "convergence": sections.convergence_section(tables, scenarios),
        "failures": sections.failures_section(tables, results),
        "trajectories": sections.trajectories_section(
            tables, trajectories, results,
            sections.MAX_REPRODUCTION_TRAJECTORIES if reproduction["enabled"] else sections.MAX_TRAJECTORIES),
        "reproduction": reproduction,
        "rates": rate_section(tables, config),
        "review": review_section(tables, config),
        "rare": rare_section(tables),
    }


def _environment() -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.FileSystemLoader(str(Path(__file__).parent)),
                              autoescape=True, undefined=jinja2.StrictUndefined,
                              trim_blocks=True, lstrip_blocks=True)


def render_report(study: Mapping[str, Any], tables: Mapping[str, pd.DataFrame], results: pd.DataFrame,
                  trajectories: pd.DataFrame) -> str:
    """The self-contained HTML page of a study (see :func:`build_context` for the inputs); its
    figures are drawn on every core (:func:`.cells.drawing_in_parallel`)."""
    with drawing_in_parallel():
        context = build_context(study, tables, results, trajectories)
    return _environment().get_template(TEMPLATE_NAME).render(**context)
