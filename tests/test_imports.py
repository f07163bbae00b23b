"""Imports run one way, as the data flows (envs -> rollout -> buffers -> her -> normalizer ->
ddpg -> agent -> train -> experiment -> record -> viewer, course, sweep -> cli): no module
imports one that imports it back, lazy imports inside functions and type-checking-only imports
included, and no module of that chain imports one further down it."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "her_lab"


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in PACKAGE.rglob("*.py")}


def _imports(path: Path) -> set[str]:
    """The her_lab modules ``path`` imports anywhere (``if TYPE_CHECKING:`` too: a cycle in the design)."""
    tree = ast.parse(path.read_text())
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "her_lab":
            subs = {f"{node.module}.{a.name}" for a in node.names} & MODULES.keys()
            found |= subs if subs and len(subs) == len(node.names) else {node.module}
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "her_lab"}
    return found - {_module_name(path)}


def test_there_are_no_import_cycles():
    graph = {name: _imports(path) for name, path in MODULES.items()}
    cycles = []
    for start in graph:
        stack = [[start]]
        while stack:
            path = stack.pop()
            for nxt in graph.get(path[-1], ()):
                if nxt == start:
                    cycles.append(" -> ".join([*path, nxt]))
                elif nxt not in path:
                    stack.append([*path, nxt])
    assert not cycles, "import cycles:\n" + "\n".join(sorted(set(cycles))[:20])


def test_argparse_stays_in_the_cli():
    users = sorted(name for name, path in MODULES.items() if name != "her_lab.cli" and "argparse" in path.read_text())
    assert not users, f"argparse outside cli.py: {users}"


# The data flow of the docstring, as stages; modules off the chain (config, networks, stats,
# evaluate, sweep, ...) may sit anywhere as long as they make no cycle.
STAGES = [("envs",), ("rollout",), ("buffers",), ("her",), ("normalizer",), ("ddpg",), ("agents", "goal_agent"),
          ("train_ddpg", "train_her"), ("experiment",), ("record",), ("viewer", "course", "sweep"), ("cli",)]


def _stage(module: str) -> int | None:
    parts = module.split(".")
    return next((i for i, names in enumerate(STAGES) if len(parts) > 1 and parts[1] in names), None)


def test_the_chain_imports_only_earlier_stages():
    missing = [name for names in STAGES for name in names if f"her_lab.{name}" not in MODULES]
    assert not missing, f"a stage names a module that does not exist: {missing}"
    backward = sorted(f"{name} -> {imp}" for name, path in MODULES.items() for imp in _imports(path)
                      if _stage(name) is not None and _stage(imp) is not None and _stage(imp) > _stage(name))
    assert not backward, "imports against the data flow:\n" + "\n".join(backward)
