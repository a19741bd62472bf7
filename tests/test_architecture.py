"""The architecture docs/architecture.md draws, checked: every stage of dvc.yaml depends on exactly the code
it runs (so a change to that code reruns it, and nothing else does), no import cycle, no stage
imports another, no module of pipeline/ over 500 lines without a reason at its top, none over
600 that is not named with its one job, and no reference to a file outside the repository."""

from pathlib import Path

import pytest
import yaml

from tests.helpers import REPO, direct_imports, import_closure, pipeline_modules

MODULES = pipeline_modules(REPO / "pipeline")
STAGES = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]


def code_deps(stage: str) -> set[str]:
    return {d for d in STAGES[stage]["do"]["deps"] if d.startswith("pipeline")}


def covered(path: Path, deps: set[str]) -> bool:
    relative = path.relative_to(REPO).as_posix()
    return any(relative == d or relative.startswith(d.rstrip("/") + "/") for d in deps)


@pytest.mark.parametrize("stage", sorted(STAGES))
def test_each_stage_depends_on_exactly_the_code_it_runs(stage):
    # the stage module and the study schema whose object every stage receives (its methods run
    # inside the stage); the command line itself (pipeline.cli.commands) only parses and dispatches
    closure = import_closure(f"pipeline.stages.{stage}", MODULES) | import_closure("pipeline.study.load", MODULES)
    files = {MODULES[name] for name in closure}
    deps = code_deps(stage)
    missing = sorted(p.relative_to(REPO).as_posix() for p in files if not covered(p, deps))
    assert not missing, f"{stage} runs code its deps do not list: {missing}"
    for dep in deps:
        inside = [p for p in files if covered(p, {dep})]
        assert inside, f"{stage} lists {dep}, which it never imports"
        if (REPO / dep).is_dir():  # a folder dep: the stage runs every module in it
            every = {p for p in MODULES.values() if covered(p, {dep})}
            assert every <= files, f"{stage} lists the folder {dep} but runs only part of it: " \
                                   f"{sorted(p.name for p in every - files)} are not imported"


def test_no_import_cycle_and_no_stage_imports_another():
    graph = {name: direct_imports(path, name, MODULES) for name, path in MODULES.items()}
    stages = {name for name in graph if name.startswith("pipeline.stages.")}
    for stage in stages:
        assert not (graph[stage] & (stages - {stage})), f"{stage} imports another stage"
    for name, targets in graph.items():
        if not name.startswith("pipeline.stages") and name not in ("pipeline.cli.commands", "pipeline.__main__"):
            assert not any(t.startswith("pipeline.stages") for t in targets), f"{name} imports a stage"
    state = {}

    def visit(node, trail):
        if state.get(node) == "done":
            return
        assert state.get(node) != "open", "import cycle: " + " -> ".join(trail + [node])
        state[node] = "open"
        for target in sorted(graph.get(node, ())):
            if target != node and not node.startswith(target + "."):  # a package's own __init__
                visit(target, trail + [node])
        state[node] = "done"

    for name in sorted(graph):
        visit(name, [])


def test_long_modules_say_why_at_their_top():
    for path in MODULES.values():
        lines = path.read_text().splitlines()
        if len(lines) > 500:
            head = " ".join(lines[:60]).lower()
            assert "long because" in head, f"{path.relative_to(REPO)} has {len(lines)} lines and no reason at its top"


#: The modules of more than LONGEST lines, each with the one job that keeps it whole. Anything
#: else over the bound mixes jobs until shown otherwise: split it, or add it here with its reason.
ONE_JOB_MODULES = {
    "pipeline/model/kernel/adaptive.py": "the adaptive RK4 kernel: its lane buffer, step choice, observation, "
                                         "events and member queue read only a lane's own rows, together",
    "pipeline/reference/data_dictionary.py": "data: one entry per column of every table the pipeline writes",
    "pipeline/study/schema.py": "the study file's schema: one small pydantic model per section, the one place "
                                "a user reads for the file's keys",
    "pipeline/analysis/rates/hazard.py": "rate statistics: the onset rate, its burn-in tests and comparisons "
                                         "share one validation of counts and exposures",
    "pipeline/analysis/rates/tables.py": "the rate tables: onset and impact rates, shares and survival share one "
                                         "burn-in search and one rule for retired members",
}
LONGEST = 600


def long_modules(root: Path) -> tuple[list[str], list[str]]:
    """(modules over LONGEST lines that ONE_JOB_MODULES does not name, names it lists that are
    not over LONGEST lines) of the package folder ``root``."""
    lengths = {path.relative_to(root.parent).as_posix(): len(path.read_text().splitlines())
               for path in pipeline_modules(root).values()}
    unexplained = sorted(f"{name} ({n} lines)" for name, n in lengths.items() if n > LONGEST and name not in ONE_JOB_MODULES)
    stale = sorted(name for name in ONE_JOB_MODULES if lengths.get(name, 0) <= LONGEST)
    return unexplained, stale


def test_no_module_over_600_lines_mixes_jobs():
    unexplained, stale = long_modules(REPO / "pipeline")
    assert not unexplained, f"modules over {LONGEST} lines not named in ONE_JOB_MODULES: {unexplained}"
    assert not stale, f"ONE_JOB_MODULES names modules that are no longer long (or gone): {stale}"


def test_the_long_module_rule_refuses_a_module_it_does_not_name(tmp_path):
    """The rule above is not vacuous: a 601-line module it does not name is reported, and so is
    every named one that is gone."""
    module = tmp_path / "pipeline" / "grab_bag.py"
    module.parent.mkdir()
    module.write_text("x = 1\n" * (LONGEST + 1))
    unexplained, stale = long_modules(tmp_path / "pipeline")
    assert unexplained == [f"pipeline/grab_bag.py ({LONGEST + 1} lines)"]
    assert stale == sorted(ONE_JOB_MODULES)


def test_no_reference_outside_the_repository():
    tracked = [p for p in REPO.rglob("*") if p.is_file() and p.suffix in (".py", ".md", ".yaml", ".j2", ".toml")
               and ".git" not in p.parts and "egg-info" not in str(p) and ".pytest_cache" not in p.parts]
    for path in tracked:
        text = path.read_text(errors="replace")
        # the words are built from pieces, so that this file does not cite them itself
        for word in ("MODEL" + ".md", "DESIGN" + ".md", "../" + "shared", "shared" + "/seed"):
            assert word not in text, f"{path.relative_to(REPO)} cites {word}"


def test_the_vocabulary_names_the_kernel_statuses():
    """The model defines the status words (it must not import the vocabulary, or a label change
    would rerun the simulation); the vocabulary's Status must say the same words, in order."""
    from pipeline.model.solver import STATUS_NAMES
    from pipeline.reference.vocabulary import Status

    assert list(STATUS_NAMES.values()) == [s.value for s in Status]


#: The floors of pipeline/, from the ground up (docs/architecture.md draws them): a module may
#: import its own floor and the floors below, never one above.
FLOORS = (
    ("pipeline", "pipeline.model"),  # the package's __init__ (its version) and the physics
    ("pipeline.reference",),  # the words, the paper, the data dictionary
    ("pipeline.study",),  # the study schema, loading it, the seeded designs
    ("pipeline.store",),  # data/: layout, provenance, verified Parquet, the lock
    ("pipeline.execution",),  # the worker, batches, cluster, rare-event runs, replays, forking
    ("pipeline.analysis",),  # pure functions of tables
    ("pipeline.report",),  # a pure view of the tables
    ("pipeline.stages",),  # one module per dvc.yaml stage
    ("pipeline.cli", "pipeline.bench", "pipeline.__main__"),  # the bha command
)


def floor_of(name: str) -> int:
    """The floor of module ``name``: the floor of its longest prefix in :data:`FLOORS` (``pipeline``
    itself is only the package's ``__init__``)."""
    best = max(((len(prefix), floor) for floor, prefixes in enumerate(FLOORS) for prefix in prefixes
                if name == prefix or ("." in prefix and name.startswith(prefix + "."))), default=None)
    if best is None:
        raise AssertionError(f"{name} is on no floor of FLOORS: add its package there")
    return best[1]


def imports_upward(graph: dict[str, set[str]]) -> list[str]:
    return sorted(f"{name} imports {target}" for name, targets in graph.items() for target in targets
                  if floor_of(target) > floor_of(name))


def test_no_module_imports_a_floor_above_its_own():
    graph = {name: direct_imports(path, name, MODULES) for name, path in MODULES.items()}
    assert not imports_upward(graph)


def test_the_floor_check_refuses_an_upward_import():
    # the check above must be able to fail: the physics importing the store, a store module
    # importing the analysis, and a module on no floor are all refused
    assert imports_upward({"pipeline.model.solver": {"pipeline.store.files"}}) == [
        "pipeline.model.solver imports pipeline.store.files"]
    assert imports_upward({"pipeline.store.layout": {"pipeline.analysis.identity"}})
    assert not imports_upward({"pipeline.analysis.identity": {"pipeline.store.layout"}})
    with pytest.raises(AssertionError, match="on no floor"):
        floor_of("pipeline.somewhere_new")


def root_problems(root: Path) -> list[str]:
    """What is wrong with the package root ``root``: a module other than ``__init__`` and
    ``__main__``, or a package on no floor of :data:`FLOORS`."""
    problems = [f"{p.name} is a module at the root" for p in sorted(root.glob("*.py"))
                if p.name not in ("__init__.py", "__main__.py")]
    floors = {prefix.split(".")[1] for floor in FLOORS for prefix in floor if prefix.count(".") == 1}
    problems += [f"{p.name}/ is on no floor" for p in sorted(root.iterdir())
                 if p.is_dir() and (p / "__init__.py").exists() and p.name not in floors]
    return problems


def test_the_package_root_holds_only_its_init_main_and_packages():
    assert root_problems(REPO / "pipeline") == []


def test_the_root_check_refuses_a_module_and_a_package_on_no_floor(tmp_path):
    for name in ("__init__.py", "__main__.py", "worker.py"):
        (tmp_path / name).write_text("")
    (tmp_path / "helpers").mkdir()
    (tmp_path / "helpers" / "__init__.py").write_text("")
    (tmp_path / "model").mkdir()
    (tmp_path / "model" / "__init__.py").write_text("")
    assert root_problems(tmp_path) == ["worker.py is a module at the root", "helpers/ is on no floor"]
