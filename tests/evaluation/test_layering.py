"""Import layering: films and clients live below the REST API, so the orchestrator never imports
``evaluation/`` (which may import the orchestrator), and ``evaluation/`` has no import cycle.

Read from the source (every ``import``, deferred ones inside functions included), not from what
one run happens to import."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def _module(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def test_the_orchestrator_never_imports_evaluation():
    offenders = {
        _module(path): sorted(n for n in _imports(path) if n == "evaluation" or n.startswith("evaluation."))
        for path in sorted((ROOT / "orchestrator").rglob("*.py"))
    }
    assert {m: names for m, names in offenders.items() if names} == {}


def test_evaluation_modules_import_no_cycle():
    modules = {_module(path): path for path in sorted((ROOT / "evaluation").rglob("*.py"))}
    graph = {name: {n for n in _imports(path) if n in modules and n != name} for name, path in modules.items()}

    def cycle_from(start: str, node: str, seen: tuple[str, ...]) -> tuple[str, ...] | None:
        for nxt in sorted(graph[node]):
            if nxt == start:
                return (*seen, nxt)
            if nxt not in seen:
                found = cycle_from(start, nxt, (*seen, nxt))
                if found:
                    return found
        return None

    cycles = [c for name in sorted(graph) if (c := cycle_from(name, name, (name,)))]
    assert cycles == []
