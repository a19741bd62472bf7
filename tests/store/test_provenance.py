"""The fingerprint of the code that decides a result: derived from the worker's
imports, so every module on the path from a design row to its quantities is in it (the
phase-sequence draw of pipeline/study/sampling.py included), with the versions of numpy, numba and
llvmlite; a code edit changes it, a documentation edit does not; a part of other code is
recomputed."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from pipeline.store import provenance
from pipeline.store.provenance import NOT_DECIDING, code_digest, code_fingerprint, result_modules
from tests.helpers import REPO


def test_the_result_code_is_what_importing_the_worker_loads():
    """An independent check of the static walk: a fresh interpreter imports the worker, and the
    pipeline modules it then holds are the fingerprinted ones and the NOT_DECIDING ones, no other
    (a module the worker's path imports at module level cannot be missing from the fingerprint)."""
    import json
    import subprocess
    import sys

    loaded = json.loads(subprocess.run(
        [sys.executable, "-c", "import json, sys, pipeline.execution.worker; "
         "print(json.dumps(sorted(m for m in sys.modules if m == 'pipeline' or m.startswith('pipeline.'))))"],
        capture_output=True, text=True, check=True, cwd=REPO).stdout)
    modules = result_modules()
    assert set(loaded) == set(modules) | set(NOT_DECIDING)
    assert {"pipeline.execution.worker", "pipeline.study.sampling", "pipeline.model.kernel", "pipeline.model.solver",
            "pipeline.model.params", "pipeline.model.continuation"} <= set(modules)
    assert all(reason for reason in NOT_DECIDING.values())


def _copy(tmp_path: Path) -> Path:
    root = tmp_path / "pipeline"
    shutil.copytree(REPO / "pipeline", root, ignore=shutil.ignore_patterns("__pycache__"))
    return root


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))


def test_an_edit_of_the_phase_draw_changes_the_fingerprint_and_a_docstring_does_not(tmp_path):
    root = _copy(tmp_path)
    before = code_fingerprint(root)
    assert before == code_fingerprint(REPO / "pipeline")
    _edit(root / "study/sampling.py", '"""The realization seed of one realization', '"""The seed of one realization')
    assert code_fingerprint.__wrapped__(root) == before, "a docstring edit keeps the fingerprint"
    _edit(root / "study/sampling.py", "def phases_from_seed(", "def _unused():\n    return 1\n\n\ndef phases_from_seed(")
    assert code_fingerprint.__wrapped__(root) != before, "an edit of the phase draw's module changes it"


@pytest.mark.parametrize("module", ["execution/worker.py", "model/params.py", "model/kernel/fixed.py", "model/kernel/layout.py"])
def test_an_edit_anywhere_on_the_path_changes_the_fingerprint(tmp_path, module):
    root = _copy(tmp_path)
    before = code_fingerprint.__wrapped__(root)
    (root / module).write_text((root / module).read_text() + "\n_EDITED = 1\n")
    assert code_fingerprint.__wrapped__(root) != before


def test_a_new_module_imported_by_the_worker_joins_the_fingerprint(tmp_path):
    root = _copy(tmp_path)
    (root / "execution/newstep.py").write_text("SCALE = 1.0\n")
    _edit(root / "execution/worker.py", "from ..study.sampling import", "from .newstep import SCALE\nfrom ..study.sampling import")
    assert "pipeline.execution.newstep" in result_modules(root)
    before = code_fingerprint.__wrapped__(root)
    (root / "execution/newstep.py").write_text("SCALE = 2.0\n")
    assert code_fingerprint.__wrapped__(root) != before


def test_the_library_versions_enter_the_fingerprint(monkeypatch):
    before = code_fingerprint.__wrapped__(REPO / "pipeline")
    versions = provenance.library_versions()
    assert set(versions) == {"numpy", "numba", "llvmlite"}
    monkeypatch.setattr(provenance, "library_versions", lambda: {**versions, "numba": "0.0.1"})
    assert code_fingerprint.__wrapped__(REPO / "pipeline") != before


def test_code_digest_ignores_documentation_only():
    documented = 'def f(x):\n    """Twice x."""\n    # a comment\n    return 2 * x\n'
    assert code_digest(documented) == code_digest("def f(x):\n    return 2*x\n")
    assert code_digest(documented) != code_digest("def f(x):\n    return 3 * x\n")
    assert code_digest("x = 1.0\n") != code_digest("x = 1\n")
