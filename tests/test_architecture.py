"""The layers point one way: each package of ``service`` imports only those below it, no two
modules import each other (however far round), and the clients import nothing of the service.

Read from the source (``ast``), so a new import that breaks a rule fails here by name.
Imports under ``if TYPE_CHECKING:`` are annotations only and do not count.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

from .helpers import ROOT

#: Lowest first: a package may import the packages of any earlier layer, and its own.
LAYERS: list[set[str]] = [
    # "service" is the package's own __init__ (its __version__).
    {"service", "lazy", "jsontypes", "hosts", "rotation", "storage", "database"},
    {"accounts", "motion"},
    {"usd"},
    {"render", "datasets"},
    {"analysis", "assets"},
    {"jobs"},
    {"api"},
    {"cli"},
    {"__main__"},
]
#: Most lines a module of the service or the clients may have.
MAX_LINES = 400


def _modules(folder: Path, package: str) -> dict[str, Path]:
    found = {}
    for path in folder.rglob("*.py"):
        parts = (package, *path.relative_to(folder).with_suffix("").parts)
        found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def _imports(name: str, path: Path, known: set[str]) -> Iterator[str]:
    """The modules of ``known`` that module ``name`` imports when it is imported."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            node.body = []
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            module = ".".join([*base, *([node.module] if node.module else [])])
            targets = [f"{module}.{alias.name}" for alias in node.names] + [module]
        else:
            continue
        for target in targets:
            while target and target not in known:  # a name imported from a module
                target = target.rpartition(".")[0]
            if target and target != name:
                yield target


def _graph() -> dict[str, set[str]]:
    modules = _modules(ROOT / "service", "service")
    known = set(modules)
    return {name: set(_imports(name, path, known)) for name, path in modules.items()}


def _layer(module: str) -> int:
    package = module.split(".")[1] if "." in module else "service"
    return next(i for i, layer in enumerate(LAYERS) if package in layer)


def test_each_package_imports_only_the_layers_below_it() -> None:
    wrong = [
        f"{module} imports {target}"
        for module, targets in _graph().items()
        for target in targets
        if _layer(target) > _layer(module)
        or (_layer(target) == _layer(module) and target.split(".")[:2] != module.split(".")[:2])
    ]
    assert wrong == []


def test_no_modules_import_each_other() -> None:
    graph = _graph()
    # A package's __init__ importing its own modules is how it re-exports them: not a cycle.
    edges = {
        module: {t for t in targets if not t.startswith(module + ".")}
        for module, targets in graph.items()
    }
    cycles, state = [], dict.fromkeys(edges, "new")

    def visit(module: str, path: list[str]) -> None:
        state[module] = "open"
        for target in edges[module]:
            if state[target] == "open":
                cycles.append([*path[path.index(target) :], target])
            elif state[target] == "new":
                visit(target, [*path, target])
        state[module] = "done"

    for module in edges:
        if state[module] == "new":
            visit(module, [module])
    assert cycles == []


def test_the_clients_import_nothing_of_the_service() -> None:
    client = _modules(ROOT / "clients" / "arcball_client", "arcball_client")
    everything = set(client) | set(_modules(ROOT / "service", "service"))
    reached = {t for name, path in client.items() for t in _imports(name, path, everything)}
    assert not {t for t in reached if t.startswith("service")}
    for script in (ROOT / "clients" / "web").glob("*.js"):
        assert "/service/" not in "".join(
            line for line in script.read_text().splitlines() if line.startswith("import")
        )


def test_no_module_is_over_400_lines() -> None:
    sources = [
        *(ROOT / "service").rglob("*.py"),
        *(ROOT / "clients" / "arcball_client").rglob("*.py"),
    ]
    sources += (ROOT / "clients" / "web").glob("*.js")
    long = {
        str(path.relative_to(ROOT)): lines
        for path in sources
        if (lines := len(path.read_text(encoding="utf-8").splitlines())) > MAX_LINES
    }
    assert long == {}


def test_a_lazy_package_names_no_module_as_one_of_its_names() -> None:
    """Importing a module sets its package's attribute of that name: a lazily exported name
    that is also a module's would be the module or the function by import order."""
    for init in (ROOT / "service").rglob("__init__.py"):
        source = init.read_text(encoding="utf-8")
        if "lazy_exports(" not in source:
            continue
        exported = next(
            ast.literal_eval(node.value)
            for node in ast.parse(source).body
            if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "__all__"
        )
        modules = {path.stem for path in init.parent.glob("*.py")}
        assert not set(exported) & modules, init
