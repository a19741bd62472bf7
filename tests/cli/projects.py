"""Scratch projects the command-line tests build: the tiny study set up for ``bha extend``, and a
git history of a study's kept files (metrics and plot CSVs) for ``bha compare``."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

from tests.helpers import write_study

#: git's identity for the scratch commits (a CI machine may have none configured).
ENV = {**os.environ, "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
       "GIT_COMMITTER_EMAIL": "t@t"}


def git(*args):
    subprocess.run(["git", *args], check=True, capture_output=True, env=ENV)


def write_kept_files(metrics: dict, ratio: float) -> None:
    Path("data/review/plots").mkdir(parents=True, exist_ok=True)
    Path("data/review/metrics.json").write_text(json.dumps(metrics))
    Path("data/review/plots/rate_ratio.csv").write_text(
        f"label,estimate,low,high,verdict\nc / op,{ratio},{ratio / 2},{ratio * 2},safer\n")
    Path("data/review/plots/rate_curve.csv").write_text(
        "series,candidate,weight_on_bit,rpm,rate_per_hour,ci_low,ci_high,classification\n"
        + "".join(f"b at 20 kN,b,20000,{rpm},{rpm / 10 * ratio},0,1,safe\n" for rpm in (40, 41, 42)))


def write_extend_study(root: Path) -> None:
    """The tiny study at 4 s in 6 sub-windows, keeping end states, edited as text so that its
    comments stay (a fixed burn-in keeps the window's start, so each round continues)."""
    path = Path(root) / write_study(root)
    text = path.read_text()
    text = text.replace("execution:\n", "execution:\n  keep_end_states: true\n")
    text = text.replace("  t_end: 3.0\n", "  t_end: 4.0\n  sub_windows: 6\n")
    path.write_text(text)
