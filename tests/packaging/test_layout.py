"""The package layout: no circular imports, no hidden function-local imports of our own modules.

Every module of ``ssmr_mj`` (with ``ssmr_mj.controllers``, installed from ``controllers/``) must
import on its own in a fresh interpreter, the module-level imports between modules must form no
cycle, and an ``import`` of a project module inside a function must be in ``LOCAL_IMPORTS`` with
its reason.
"""

from __future__ import annotations

import argparse
import ast
import importlib
import json
import subprocess
import sys
import tomllib
from pathlib import Path

from ssmr_mj import cli

REPO = Path(__file__).resolve().parents[2]
ROOTS = ((REPO / "ssmr_mj", "ssmr_mj"), (REPO / "controllers", "ssmr_mj.controllers"))

LOCAL_IMPORTS: dict[tuple[str, str], str] = {
    ("ssmr_mj.cli", "ssmr_mj.run.registry"): "only with --import-controller: `ssmr --help` "
    "imports no project module beyond errors (start-up time)",
    ("ssmr_mj.cli.run", "ssmr_mj.log.mcap.reader"): "only with --scenario LOG.mcap: a run "
    "from flags or a scenario file reads no log (the reader's imports, start-up time)",
    ("ssmr_mj.run.scenario_run", "ssmr_mj.log.mcap.reader"): "only for a batch's --resume "
    "(log_final_status): a run writes its log and reads none (start-up time)",
    ("ssmr_mj.cli.replay", "ssmr_mj.replay.plots"): "only with --plot (matplotlib)",
    ("ssmr_mj.cli.replay", "ssmr_mj.replay.video"): "only with --video (renderer, Pillow, ffmpeg)",
    ("ssmr_mj.cli.replay", "ssmr_mj.replay.verify"): "only with --verify (re-simulation, mujoco)",
    ("ssmr_mj.replay.data", "ssmr_mj.log.mcap.reader"): (
        "only when RunData.log is asked for: load_run reads the log in one pass without it"
    ),
    ("ssmr_mj.scenario.core", "ssmr_mj.terrain"): "the terrain imports mujoco; parsing and "
    "listing scenarios (`ssmr scenarios`, batch expansion) must not",
}
"""(importing module, imported module) -> why the import is inside a function."""


def project_modules() -> dict[str, Path]:
    """Returns every module of the installed ``ssmr_mj`` package by dotted name."""
    out = {}
    for base, package in ROOTS:
        for path in sorted(base.rglob("*.py")):
            parts = list(path.relative_to(base).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([package, *parts])] = path
    return out


def _imports(name: str, path: Path) -> tuple[set[str], list[tuple[int, str]]]:
    """Returns (module-level project imports, function-local project imports with line)."""
    top: set[str] = set()
    local: list[tuple[int, str]] = []
    modules = project_modules()

    def targets(node: ast.Import | ast.ImportFrom) -> list[str]:
        if isinstance(node, ast.Import):
            return [a.name for a in node.names]
        base = node.module or ""
        # ``from ssmr_mj.robot import names`` imports the module ssmr_mj.robot.names
        subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in modules]
        return subs or [base]

    def visit(node: ast.AST, in_function: bool, type_checking: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.Import | ast.ImportFrom):
                for target in targets(child):
                    if target == "ssmr_mj" or target.startswith("ssmr_mj."):
                        if in_function:
                            local.append((child.lineno, target))
                        elif not type_checking:
                            top.add(target)
            visit(
                child,
                in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef),
                type_checking
                or (isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test)),
            )

    visit(ast.parse(path.read_text(encoding="utf-8")), False, False)
    return top, local


def _graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports at module level (packages count as modules)."""
    modules = project_modules()
    graph = {}
    for name, path in modules.items():
        top, _ = _imports(name, path)
        deps = set()
        for target in top:
            # importing a.b.c also runs a and a.b
            parts = target.split(".")
            for i in range(2, len(parts) + 1):
                prefix = ".".join(parts[:i])
                if prefix in modules and prefix != name and not name.startswith(prefix + "."):
                    deps.add(prefix)
        graph[name] = deps
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """Returns one import cycle of ``graph``, or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for dep in sorted(graph.get(node, ())):
            if state.get(dep) == 1:
                return stack[stack.index(dep) :] + [dep]
            if dep not in state and (found := visit(dep)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_module_level_imports_have_no_cycle():
    assert _cycle(_graph()) is None


def test_every_module_imports_alone_in_a_fresh_interpreter():
    names = sorted(project_modules())
    script = (
        "import importlib, json, sys, traceback\n"
        "failed = {}\n"
        f"for name in {names!r}:\n"
        "    for key in [k for k in sys.modules if k == 'ssmr_mj' or k.startswith('ssmr_mj.')]:\n"
        "        del sys.modules[key]\n"
        "    try:\n"
        "        importlib.import_module(name)\n"
        "    except BaseException:\n"
        "        failed[name] = traceback.format_exc(limit=3)\n"
        "print(json.dumps(failed))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=600, check=True
    )
    failed = json.loads(out.stdout.strip().splitlines()[-1])
    assert failed == {}


def test_function_local_project_imports_are_listed_with_their_reason():
    found = set()
    for name, path in project_modules().items():
        for line, target in _imports(name, path)[1]:
            found.add((name, target))
            assert (name, target) in LOCAL_IMPORTS, f"{path}:{line}: move `{target}` to the top"
    assert set(LOCAL_IMPORTS) <= found, "LOCAL_IMPORTS lists imports that are gone"


def test_help_imports_no_command_module_and_no_mujoco():
    script = (
        "import sys\n"
        "from ssmr_mj import cli\n"
        "try:\n"
        "    cli.main(['--help'])\n"
        "except SystemExit:\n"
        "    pass\n"
        "print(sorted(m for m in sys.modules if m.startswith(('ssmr_mj.cli.', 'mujoco'))))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=True
    )
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_ssmr_run_imports_no_log_reader_and_no_toml_parser():
    # start-up time: a run from flags writes a log and parses no TOML (docs/performance.md)
    script = (
        "import sys\n"
        "import ssmr_mj.cli.run\n"
        "print(sorted(m for m in sys.modules if m in "
        "('tomllib', 'mcap.reader', 'ssmr_mj.log.mcap.reader')))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=True
    )
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_the_command_table_matches_each_command_module():
    for name, (module, help_text) in cli.COMMANDS.items():
        parser = argparse.ArgumentParser()
        subparsers = parser.add_subparsers()
        importlib.import_module(module).add_parser(subparsers)
        assert list(subparsers.choices) == [name], module
        (action,) = subparsers._choices_actions
        assert action.help == help_text, name


def test_pyproject_lists_every_package():
    pyproject = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    listed = set(pyproject["tool"]["setuptools"]["packages"])
    packages = {name for name, path in project_modules().items() if path.name == "__init__.py"}
    assert packages - listed == set()


LAYERS = (
    "errors",
    "paths",
    "terrain",
    "robot",
    "plants",
    "task",
    "faults",
    "controllers",
    "scenario",
    "run",
    "envs",  # the tracking task for agents is built like every run (scenario_run.build_run)
    "log",
    "replay",
    "batch",
    "cli",
    "docs_tables",
)
"""The packages in the order of the run path: each may import the ones before it."""

BACK_EDGES: dict[tuple[str, str], str] = {
    ("ssmr_mj.robot.suspension_study", "ssmr_mj.plants.base"): "a study run on the MuJoCo plant",
    ("ssmr_mj.robot.suspension_study", "ssmr_mj.plants.mujoco"): "a study run on the MuJoCo plant",
    ("ssmr_mj.terrain.params", "ssmr_mj.task.trajectories"): "the default arena is the S path's "
    "extent",
    (
        "ssmr_mj.terrain.presets",
        "ssmr_mj.task.trajectories",
    ): "presets place features on the S path",
    ("ssmr_mj.terrain.fields", "ssmr_mj.scenario.tomlio"): "tomlio checks every parameter table",
    ("ssmr_mj.faults.base", "ssmr_mj.scenario.tomlio"): "tomlio checks every parameter table",
    ("ssmr_mj.scenario.core", "ssmr_mj.run.registry"): "a scenario resolves its controller by name",
    ("ssmr_mj.run.scenario_run", "ssmr_mj.log.mcap"): "reads a log's final status (resume)",
    ("ssmr_mj.run.scenario_run", "ssmr_mj.log.mcap.files"): "drops an empty log reservation",
    ("ssmr_mj.run.scenario_run", "ssmr_mj.log.run"): "names the run's log (default_log_path)",
    ("ssmr_mj.run.scenario_run", "ssmr_mj.log.scenario"): "opens the run's log (scenario_logger)",
}
"""Imports against ``LAYERS`` that remain (module, imported module) -> why; none may be added."""


def test_imports_follow_the_run_path_except_the_known_back_edges():
    def layer(module: str) -> int:
        return LAYERS.index(module.split(".")[1]) if module.count(".") else -1

    found = {}
    modules = project_modules()
    for name, path in modules.items():
        for dep in _imports(name, path)[0] & set(modules):
            if dep.split(".")[1:2] in (["mjcf"], ["scenarios"]) or dep == "ssmr_mj":
                continue  # data packages and the version
            if layer(dep) > layer(name):
                found[(name, dep)] = BACK_EDGES.get((name, dep), "NEW")
    assert found == BACK_EDGES
