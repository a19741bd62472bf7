"""``bha compare REV...``: the metrics and curves of several commits or DVC experiments side by side,
in one self-contained HTML page that opens with no network (DVC's own ``dvc plots diff`` page
loads vega from a CDN).

A revision is anything git resolves (``HEAD``, ``main``, a commit, a tag), a DVC experiment's name
(``dvc exp show`` lists them; its ref is ``refs/exps/.../<name>``) or ``workspace`` (the files as
they are now). What is compared is what git keeps of every study: ``data/<study>/metrics.json`` and
the plot CSVs under ``data/<study>/plots/`` (docs/guide/study.md, "Data layout"). The large data stay in DVC's
cache and are not read.

Revisions are resolved and their files read with git itself (rev-parse, refs/exps, ls-tree, show), not
``dvc.api``: ``metrics_show`` and ``exp_show`` refuse a repository without DVC, and ``DVCFileSystem`` shows
git's files and DVC's outputs as one tree (listing ``data/`` fails where DVC's cache lacks an output), reads
the workspace for an empty name and fails inside scmrepo on the name of a tree (``HEAD:data``) instead of
refusing it.
"""

from __future__ import annotations

import html
import io
import json
import re
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ..model.params import ConfigError
from ..report.cells import embed_figure
from ..report.style import figure_style
from ..store.atomic import write_atomic
from ..store.files import file_problem

WORKSPACE = "workspace"

#: A curve figure names its lines in a legend up to this many; beyond, the legend would hide the plot.
MAX_LEGEND_LINES = 16

#: The plot CSVs a comparison draws, and how: the x and y columns and the kind of figure.
CURVES = {
    "rate_curve": ("rpm", "rate_per_hour", "series", "first wall contacts per hour"),
    "convergence_probability": ("sample_size", "half_width", "scenario", "95 % half-width of P(contact after burn-in)"),
}
INTERVALS = {
    "rate_ratio": "first-contact rate, candidate over baseline",
    "rare_events": "P(contact after burn-in), subset simulation",
}


@dataclass
class Revision:
    """One revision's kept files: ``metrics[study]`` and ``plots[study][name]``."""

    name: str
    commit: str
    metrics: dict[str, dict] = field(default_factory=dict)
    plots: dict[str, dict[str, pd.DataFrame]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)  # plot files it keeps that the page cannot draw, and why


def _git(root: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=60)


#: Where git looks up a short ref name (gitrevisions(7)), in its order; a name found in more than
#: one of them (a tag and a branch, say) is ambiguous, and git would pick one without a word.
SHORT_REF_PLACES = ("refs/{}", "refs/tags/{}", "refs/heads/{}", "refs/remotes/{}", "refs/remotes/{}/HEAD")


#: Where a revision expression's ref name ends (gitrevisions(7)): ``name~2``, ``name^0``,
#: ``name^{commit}``, ``name@{1}``, ``name:path``. None of these may stand in a ref name
#: (git-check-ref-format(1)), so the name before the first of them is the ref git looks up.
REVISION_SUFFIX = re.compile(r"[~^:]|@\{")


def resolve(root: Path, name: str) -> str:
    """The commit of ``name`` (a git revision or a DVC experiment's name); ConfigError otherwise,
    also where the name is ambiguous: two refs of that short name (a tag and a branch), or a ref
    and a DVC experiment, or two experiments, or ``workspace`` where a ref has that name; and the
    same for the ref a revision expression starts from (``twin~0`` where ``twin`` is a tag and a
    branch), which git would resolve to one of them without a word. A full name
    (``refs/tags/v1``) or a commit is never ambiguous."""
    refs = _git(root, "for-each-ref", "--format=%(refname) %(objectname)")
    all_refs = dict(line.split(" ", 1) for line in refs.stdout.splitlines() if " " in line)
    base = REVISION_SUFFIX.split(name, maxsplit=1)[0]
    named = [] if base.startswith("refs/") or not base else [
        ref for ref in (place.format(base) for place in SHORT_REF_PLACES) if ref in all_refs]
    if name == WORKSPACE:
        if named:
            raise ConfigError("REV", f"'{WORKSPACE}' names the working tree and also {', '.join(named)}; give the "
                              "full name (or the commit) for the ref", "command line")
        return WORKSPACE
    experiments = [ref for ref in all_refs if ref.startswith("refs/exps/") and ref.rsplit("/", 1)[-1] == base]
    candidates = named + experiments
    if len(candidates) > 1:
        what = repr(name) if base == name else f"{name!r} starts from {base!r}, which"
        raise ConfigError("REV", f"{what} is ambiguous: it names {', '.join(candidates)}; give one of these full "
                          "names (or the commit) instead", "command line")
    done = _git(root, "rev-parse", "--verify", "--quiet", f"{name}^{{commit}}")
    if done.returncode == 0:
        return done.stdout.strip()
    if experiments:
        return all_refs[experiments[0]].strip()
    raise ConfigError("REV", f"{name!r} is neither a git revision nor a DVC experiment of this repository "
                      "(git log, dvc exp show)", "command line")


def _files(root: Path, commit: str) -> list[str]:
    if commit == WORKSPACE:
        return sorted(str(p.relative_to(root)) for p in root.glob("data/*/metrics.json")) + \
            sorted(str(p.relative_to(root)) for p in root.glob("data/*/plots/*.csv"))
    done = _git(root, "ls-tree", "-r", "--name-only", commit, "--", "data")
    return [line for line in done.stdout.splitlines()
            if line.endswith("/metrics.json") or ("/plots/" in line and line.endswith(".csv"))]


#: The most bytes a kept file may have: metrics.json and plot CSVs are a few kB.
MAX_KEPT_BYTES = 16 << 20


def _read(root: Path, commit: str, path: str, name: str) -> str | None:
    """The text of ``path`` at ``commit``; None where it is not UTF-8 (the caller says so)."""
    if commit == WORKSPACE:
        problem = file_problem(root / path, MAX_KEPT_BYTES)  # a pipe, a device, a link to one: never opened
        if problem is not None:
            raise ConfigError("REV", f"{path} in the workspace {problem}: not a file bha keeps", "command line")
        with open(root / path, "rb") as handle:  # at most the bound, should the file grow meanwhile
            raw = handle.read(MAX_KEPT_BYTES + 1)
    else:
        done = subprocess.run(["git", "-C", str(root), "show", f"{commit}:{path}"], capture_output=True, timeout=60)
        if done.returncode != 0:
            raise ConfigError("REV", f"cannot read {path} at {name}: {done.stderr.decode(errors='replace').strip()}",
                              "command line")
        raw = done.stdout
    if len(raw) > MAX_KEPT_BYTES:
        raise ConfigError("REV", f"{path} at {name} is larger than {MAX_KEPT_BYTES >> 20} MiB: not a file bha keeps",
                          "command line")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return None


def _metrics(text: str | None, path: str, name: str) -> dict:
    """A metrics.json's object, or ConfigError naming the file and the revision."""
    if text is None:
        raise ConfigError("REV", f"{path} at {name} is not UTF-8 text", "command line")
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError("REV", f"{path} at {name} is not JSON: {exc}", "command line") from None
    except RecursionError:
        raise ConfigError("REV", f"{path} at {name} nests too deep to be a metrics file", "command line") from None
    if not isinstance(value, dict):
        raise ConfigError("REV", f"{path} at {name} holds a JSON {type(value).__name__}, not the object of "
                          "metrics bha writes", "command line")
    try:
        flatten(value)
    except RecursionError:
        raise ConfigError("REV", f"{path} at {name} nests too deep to be a metrics file", "command line") from None
    return value


#: The most a page draws of one plot CSV of one revision, so that its cost stays bounded (a page
#: of the shipped studies draws a few hundred rows in seconds): the rows of a curve, its lines, and
#: the rows of an interval plot (each a row of the figure, 0.35 inch high per revision). Beyond
#: them a plot is not drawn, and the page and the terminal say so with its size.
MAX_CURVE_ROWS = 20_000
MAX_CURVE_LINES = 64
MAX_INTERVAL_ROWS = 100

#: The columns each drawn plot needs: (any type, numeric).
PLOT_COLUMNS = {**{plot: ((series,), (x, y)) for plot, (x, y, series, _) in CURVES.items()},
                **{plot: (("label",), ("estimate", "low", "high")) for plot in INTERVALS}}


def _plot(text: str | None, path: str, name: str) -> tuple[pd.DataFrame | None, str | None]:
    """(the plot's table, None), or (None, why the page cannot draw it); (None, None) for an empty file."""
    if text is None:
        return None, f"{path} at {name} is not UTF-8 text: not drawn"
    try:
        frame = pd.read_csv(io.StringIO(text))
    except pd.errors.EmptyDataError:
        return None, None  # an empty plot file (a study without that plot)
    except (pd.errors.ParserError, ValueError) as exc:
        return None, f"{path} at {name} is not a CSV table ({type(exc).__name__}): not drawn"
    named, numeric = PLOT_COLUMNS.get(Path(path).stem, ((), ()))
    missing = [column for column in (*named, *numeric) if column not in frame.columns]
    if missing:
        plural = "s" if len(missing) > 1 else ""
        return None, f"{path} at {name} lacks the column{plural} {', '.join(missing)}: not drawn"
    bad = [column for column in numeric if not pd.api.types.is_numeric_dtype(frame[column])]
    if bad:
        return None, f"{path} at {name} has column{'s' if len(bad) > 1 else ''} {', '.join(bad)} not numeric: not drawn"
    plot = Path(path).stem
    if plot in CURVES:
        lines = frame[CURVES[plot][2]].nunique()
        if len(frame) > MAX_CURVE_ROWS or lines > MAX_CURVE_LINES:
            return None, (f"{path} at {name} has {len(frame):,} rows in {lines:,} lines, more than the "
                          f"{MAX_CURVE_ROWS:,} rows and {MAX_CURVE_LINES} lines a comparison draws: not drawn")
    elif plot in INTERVALS and len(frame) > MAX_INTERVAL_ROWS:
        return None, (f"{path} at {name} has {len(frame):,} rows, more than the {MAX_INTERVAL_ROWS} a comparison "
                      "draws: not drawn")
    return frame, None


def load_revision(root: Path, name: str, studies: list[str] | None = None) -> Revision:
    """The metrics and plot CSVs ``name`` keeps, for ``studies`` (default: every study it has)."""
    commit = resolve(root, name)
    revision = Revision(name, commit)
    for path in _files(root, commit):
        parts = Path(path).parts  # data/<study>/metrics.json or data/<study>/plots/<name>.csv
        study = parts[1]
        if studies and study not in studies:
            continue
        text = _read(root, commit, path, name)
        if parts[-1] == "metrics.json":
            revision.metrics[study] = _metrics(text, path, name)
        else:
            frame, note = _plot(text, path, name)
            if note is not None:
                revision.notes.append(note)
            if frame is not None:
                revision.plots.setdefault(study, {})[Path(path).stem] = frame
    if not revision.metrics:
        wanted = f" for {', '.join(studies)}" if studies else ""
        raise ConfigError("REV", f"{name} keeps no data/<study>/metrics.json{wanted}: nothing to compare",
                          "command line")
    return revision


def flatten(metrics: dict, prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` as ``{"a.b": 1}``: the names ``dvc metrics`` gives."""
    out: dict[str, Any] = {}
    for key, value in metrics.items():
        if isinstance(value, dict):
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def metric_rows(revisions: list[Revision], study: str) -> list[dict]:
    """One row per metric of ``study``: its value at each revision and whether they differ."""
    flat = [flatten(r.metrics.get(study, {})) for r in revisions]
    keys = list(dict.fromkeys(k for f in flat for k in f))
    rows = []
    for key in keys:
        values = [f.get(key) for f in flat]
        rows.append({"metric": key, "values": values, "changed": len({json.dumps(v) for v in values}) > 1})
    return rows


def _curve_figure(revisions: list[Revision], study: str, plot: str):
    x, y, series, label = CURVES[plot]
    styles = ["-", "--", ":", "-."]
    with figure_style():
        fig, ax = plt.subplots(figsize=(7.5, 6.0), layout="constrained")
        for k, revision in enumerate(revisions):
            frame = revision.plots.get(study, {}).get(plot)
            if frame is None or frame.empty:
                continue
            for j, (name, rows) in enumerate(frame.groupby(series, sort=False)):
                rows = rows.sort_values(x)
                ax.plot(rows[x], rows[y], styles[k % len(styles)], marker="o", markersize=3, color=f"C{j % 10}",
                        label=f"{name} ({revision.name})")
        if len(ax.get_lines()) > MAX_LEGEND_LINES:
            ax.set_title(f"{study}: {plot.replace('_', ' ')}, {len(ax.get_lines())} lines, one line style per "
                         "revision (too many to name)")
        else:
            ax.legend(fontsize="x-small", ncols=2, loc="upper center", bbox_to_anchor=(0.5, -0.18))
            ax.set_title(f"{study}: {plot.replace('_', ' ')}, one line style per revision")
        if plot == "convergence_probability":
            ax.set_xscale("log")
            ax.set_yscale("log")
        else:
            ax.set_yscale("symlog", linthresh=0.1)
        ax.set_xlabel(x.replace("_", " "))
        ax.set_ylabel(label)
    return fig


def _interval_figure(revisions: list[Revision], study: str, plot: str):
    frames = [(r.name, r.plots.get(study, {}).get(plot)) for r in revisions]
    frames = [(n, f) for n, f in frames if f is not None and not f.empty]
    labels = list(dict.fromkeys(label for _, f in frames for label in f["label"]))
    with figure_style():
        fig, ax = plt.subplots(figsize=(7.5, 0.8 + 0.35 * len(labels) * len(frames)), layout="constrained")
        step = 0.8 / max(len(frames), 1)
        row_of = {label: index for index, label in enumerate(labels)}
        for k, (name, frame) in enumerate(frames):  # one artist per kind and revision, not one per row
            yi = frame["label"].map(row_of).to_numpy(dtype=float) + k * step
            ax.hlines(yi, frame["low"], frame["high"], color=f"C{k}", linewidth=2)
            ax.plot(frame["estimate"], yi, "o", color=f"C{k}", label=name)
        ax.set_yticks(np.arange(len(labels)) + 0.4 - step / 2, labels)
        ax.invert_yaxis()
        if plot == "rare_events":
            ax.set_xscale("log")
        else:
            ax.axvline(1.0, color="black", linewidth=0.8)
        ax.set_xlabel(INTERVALS[plot])
        ax.legend(fontsize="x-small", loc="best")
        ax.set_title(f"{study}: {plot.replace('_', ' ')} with 95 % intervals, one colour per revision")
    return fig


def _cell(value) -> str:
    if value is None:
        return "\u2013"
    if isinstance(value, float):
        return f"{value:.6g}"
    return html.escape(str(value))


STYLE = """
body { margin: 0; font: 15px/1.5 system-ui, sans-serif; color: #1d232a; }
main { max-width: 1120px; margin: 0 auto; padding: 1.5rem 1.25rem 3rem; }
h2 { border-bottom: 2px solid #d5dae0; margin-top: 2rem; }
.table-wrap { overflow-x: auto; }
table { border-collapse: collapse; font-size: 0.86rem; }
th, td { padding: 0.25rem 0.6rem; border-bottom: 1px solid #d5dae0; text-align: left; overflow-wrap: break-word; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.changed td { background: #fff4e0; font-weight: 600; }
figure img { max-width: 100%; height: auto; border: 1px solid #d5dae0; }
figcaption { color: #5a6470; font-size: 0.86rem; }
"""


def render(revisions: list[Revision]) -> str:
    """The comparison page: per study, the metrics table (changed rows highlighted) and the curves."""
    studies = list(dict.fromkeys(s for r in revisions for s in r.metrics))
    names = [f"{html.escape(r.name)}<br><code>{r.commit[:10]}</code>" for r in revisions]
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>bha compare</title>"
             f"<style>{STYLE}</style></head><body><main><h1>Comparison of {len(revisions)} revisions</h1>",
             "<p>Every study's metrics (<code>data/&lt;study&gt;/metrics.json</code>) and plot CSVs as each revision "
             "keeps them; a highlighted row differs between revisions.</p>"]
    notes = [note for r in revisions for note in r.notes]
    if notes:
        parts.append("<p>Not drawn:</p><ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in notes) + "</ul>")
    for study in studies:
        rows = metric_rows(revisions, study)
        changed = sum(r["changed"] for r in rows)
        parts.append(f"<section id='{html.escape(study)}'><h2>{html.escape(study)}</h2>"
                     f"<p>{changed} of {len(rows)} metrics differ.</p><div class='table-wrap'><table>"
                     "<thead><tr><th>metric</th>" + "".join(f"<th>{n}</th>" for n in names) + "</tr></thead><tbody>")
        for row in rows:
            parts.append(f"<tr class='{'changed' if row['changed'] else ''}'><td>{html.escape(row['metric'])}</td>"
                         + "".join(f"<td class='num'>{_cell(v)}</td>" for v in row["values"]) + "</tr>")
        parts.append("</tbody></table></div>")
        present = {p for r in revisions for p in r.plots.get(study, {}) if not r.plots[study][p].empty}
        for plot in CURVES:
            if plot in present:
                f = embed_figure(lambda study=study, plot=plot: _curve_figure(revisions, study, plot), "", f"{study} {plot} by revision")
                parts.append(f"<figure><img src='{f['uri']}' alt='{html.escape(f['alt'])}' width='{f['width']}'>"
                             f"</figure>")
        for plot in INTERVALS:
            if plot in present:
                f = embed_figure(lambda study=study, plot=plot: _interval_figure(revisions, study, plot), "", f"{study} {plot} by revision")
                parts.append(f"<figure><img src='{f['uri']}' alt='{html.escape(f['alt'])}' width='{f['width']}'>"
                             f"</figure>")
        parts.append("</section>")
    parts.append("</main></body></html>")
    return "".join(parts)


def compare(root: Path, names: list[str], out: Path, studies: list[str] | None = None, log=print) -> Path:
    """Load every revision, render the page and write it to ``out`` (atomically); ``log`` is told
    each plot the page does not draw, and why."""
    if len(names) < 1:
        raise ConfigError("REV", "name at least one revision (workspace, HEAD, a commit, an experiment)",
                          "command line")
    revisions = [load_revision(root, name, studies) for name in names]
    for note in (note for revision in revisions for note in revision.notes):
        log(f"not drawn: {note.removesuffix(': not drawn')}")
    return write_atomic(out, render(revisions), fsync=False)
