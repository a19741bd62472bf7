"""Which code decides a stored result, and the fingerprint that every stored result carries.

What this is for: a results part, an end state or a rare-event estimate computed by other code
must be recomputed, never mixed with this code's results. The code on the path from a design
row to its quantities is every module that :data:`RESULT_ENTRY` (the worker: it rebuilds each
member's parameters and collision sequence from the row, and runs the kernel) imports at module
level, directly or through the modules it imports, except the few :data:`NOT_DECIDING` ones
(each with the reason). The set is derived from the import statements (:func:`result_modules`),
so a new module on that path cannot be forgotten. The fingerprint (:func:`code_fingerprint`)
digests their code (the syntax tree without docstrings: a documentation edit keeps it, any code
edit changes it) together with the versions of the libraries that compute the numbers: numpy,
numba and its LLVM binding.
"""

from __future__ import annotations

import ast
import functools
import hashlib
from pathlib import Path

#: The module whose import closure decides a result (pipeline/execution/worker.py).
RESULT_ENTRY = "pipeline.execution.worker"

#: Modules on that path that decide no number, and why they are left out of the fingerprint.
NOT_DECIDING = {
    "pipeline": "the package's __init__: its version is compared beside the fingerprint (cluster.code_identity)",
    "pipeline.execution.cluster": "checks that a worker runs this code; computes nothing of a result",
}

#: The libraries whose versions enter the fingerprint: numpy (random draws of the phases, the
#: arrays), numba and llvmlite (the kernel's machine code).
LIBRARIES = ("numpy", "numba", "llvmlite")

PACKAGE_ROOT = Path(__file__).resolve().parents[1]  # pipeline/, above store/


def code_digest(source: str) -> bytes:
    """The syntax tree of Python ``source`` without its docstrings, as bytes: equal for two
    sources that differ only in comments, docstrings or layout."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body
                and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree).encode()


def _module_path(name: str, root: Path) -> Path | None:
    parts = name.split(".")[1:]
    if not parts:  # the package itself
        return root / "__init__.py"
    relative = Path(*parts)
    for candidate in (root / relative.with_suffix(".py"), root / relative / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def imported_names(node: ast.AST, package: str) -> set[str]:
    """The pipeline names an import statement ``node`` of a module in ``package`` names: the module
    it imports from and each ``module.name`` (``from . import kernel`` imports a module); empty for
    any other statement or an import from outside the package."""
    if isinstance(node, ast.ImportFrom):
        if node.level:
            base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
            target = ".".join(base + ([node.module] if node.module else []))
        else:
            target = node.module or ""
        if target.split(".")[0] != "pipeline":
            return set()
        return {target} | {f"{target}.{alias.name}" for alias in node.names}
    if isinstance(node, ast.Import):
        return {alias.name for alias in node.names if alias.name.split(".")[0] == "pipeline"}
    return set()


def _module_level_imports(path: Path, name: str) -> set[str]:
    """The pipeline modules imported by the statements of ``path`` outside any function or class
    (an import inside a function runs only when it is called)."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found: set[str] = set()

    def visit(statements):
        for node in statements:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                continue
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.dump(node.test):
                continue  # imports for readers and type checkers only: they never run
            found.update(imported_names(node, package))
            for field in ("body", "orelse", "finalbody", "handlers"):  # if/try blocks at module level
                inner = getattr(node, field, None)
                if isinstance(inner, list):
                    visit(inner)

    visit(ast.parse(path.read_text(encoding="utf-8")).body)
    return found


def result_modules(root: Path = PACKAGE_ROOT) -> dict[str, Path]:
    """{module: path} of the code that decides a result: the module-level import closure of
    :data:`RESULT_ENTRY` in the package at ``root``, without :data:`NOT_DECIDING`. Importing a
    module runs its packages' ``__init__`` too; those are in the closure as imports of their own."""
    found: dict[str, Path] = {}
    pending = [RESULT_ENTRY]
    seen: set[str] = set()
    while pending:
        name = pending.pop()
        if name in seen:
            continue
        seen.add(name)
        path = _module_path(name, root)
        if path is None:  # a name imported from a module ("from .x import f"), not a module
            continue
        parts = name.split(".")
        pending += [".".join(parts[:i]) for i in range(1, len(parts))]  # the packages it runs
        if name in NOT_DECIDING:
            continue
        found[name] = path
        pending += sorted(_module_level_imports(path, name))
    return dict(sorted(found.items()))


def library_versions() -> dict[str, str]:
    from importlib.metadata import version

    return {name: version(name) for name in LIBRARIES}


@functools.lru_cache(maxsize=None)
def code_fingerprint(root: Path = PACKAGE_ROOT) -> str:
    """A digest (16 hex digits) of the code of :func:`result_modules` and of :func:`library_versions`:
    stored with every part, end state and rare-event estimate, and compared with every worker's."""
    digest = hashlib.sha256()
    for name, path in result_modules(root).items():
        digest.update(name.encode() + b"\0" + code_digest(path.read_text(encoding="utf-8")) + b"\0")
    for name, value in library_versions().items():
        digest.update(f"{name}=={value}\0".encode())
    return digest.hexdigest()[:16]
