"""What a command costs before it does its work: ``bha --help`` (the command line's imports) and
the DVC check every stage command makes (:func:`pipeline.cli.dvc_deps.check_dvc_deps` on the quick
study, DVC's imports included), each in a fresh process, for this tree and another checkout of the
project side by side.

Run: ``python -m benchmarks.cli_startup OTHER_CHECKOUT [runs]`` (for example a ``git worktree``
of an earlier revision). The two trees alternate run by run, so that the machine's drift falls on
both; it prints the median, minimum and maximum of each, in seconds.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]

#: Times the DVC check in a process whose study is already loaded (loading is not the check's cost).
DVC_CHECK = ("import time; from pathlib import Path; from pipeline.study.load import load_study; "
             "study = load_study('configs/study-quick.yaml'); start = time.perf_counter(); "
             "from pipeline.cli.dvc_deps import check_dvc_deps; "
             "check_dvc_deps(study, 'configs/study-quick.yaml', Path('.'), 'simulate'); "
             "print(time.perf_counter() - start)")


def _help(tree: Path) -> float:
    import time

    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "pipeline", "--help"], env={**os.environ, "PYTHONPATH": str(tree)},
                   cwd=tree, check=True, capture_output=True)
    return time.perf_counter() - start


def _dvc_check(tree: Path) -> float:
    out = subprocess.run([sys.executable, "-c", DVC_CHECK], env={**os.environ, "PYTHONPATH": str(tree)},
                         cwd=tree, check=True, capture_output=True, text=True).stdout
    return float(out)


def main(argv: list[str]) -> int:
    if not argv or not (Path(argv[0]) / "pipeline").is_dir():
        print(__doc__.strip(), file=sys.stderr)
        return 2
    other, runs = Path(argv[0]).resolve(), int(argv[1]) if len(argv) > 1 else 11
    trees = {"other": other, "this": HERE}
    for what, measure in (("bha --help", _help), ("DVC check", _dvc_check)):
        times: dict[str, list[float]] = {name: [] for name in trees}
        for _ in range(runs):
            for name, tree in trees.items():
                times[name].append(measure(tree))
        for name, values in times.items():
            print(f"{what}, {name} ({trees[name]}): median {statistics.median(values):.3f} s "
                  f"(min {min(values):.3f}, max {max(values):.3f}, {runs} runs)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
