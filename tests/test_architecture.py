"""The house rules of docs/architecture.md, read from the source (no imports run).

* Each room imports only the rooms below it (the table ``MAY_IMPORT``).
* No import circles between modules, counting imports inside functions too (a circle through a
  lazy import is still a circle: neither module can be understood or changed alone).
* No module imports another module's private (``_underscore``) names.
* Only ``taichi_grains/engine/`` imports Taichi.
* No module over 600 lines and no function over 120 lines, unless ``ALLOWED_LONG`` says why.
"""

import ast
import pathlib

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "taichi_grains"

# Room -> the rooms it may import. "base" is the modules at the top of the package (errors,
# jsonutil, progress, laws, capacity, revisions, config) that everything may use.
MAY_IMPORT = {
    "base": {"base"},
    "io": {"base", "io"},
    "engine": {"base", "engine"},
    "simulation": {"base", "io", "engine", "simulation"},
    "analysis": {"base", "analysis"},
    "reference": {"base", "reference"},
    "render": {"base", "io", "analysis", "render"},
    "studies": {"base", "io", "simulation", "analysis", "studies"},
    "cli": {"base", "io", "simulation", "analysis", "render", "studies", "cli"},
}
BASE = {"errors", "jsonutil", "progress", "laws", "capacity", "revisions", "config"}
# The package root is the public facade: it re-exports from the rooms, and the rooms import
# its __version__ only.
ROOT = "taichi_grains"

ALLOWED_LONG: dict = {}
"""Module or function -> why it may be longer than the limits (none at present)."""


def modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        yield ".".join(parts), path


def room_of(name: str) -> str:
    parts = name.split(".")
    # The facade: the package root, `python -m taichi_grains`, and the old module paths.
    if len(parts) == 1 or parts[1] in ("__main__", "_legacy_paths"):
        return "root"
    if parts[1] in MAY_IMPORT:
        return parts[1]
    if parts[1] in BASE:
        return "base"
    return parts[1]  # a room the table does not know fails below


def imports_of(name: str, path: pathlib.Path):
    """(module imported, names taken, line) for every import in the file, lazy ones included."""
    tree = ast.parse(path.read_text())
    is_package = path.name == "__init__.py"
    here = name.split(".") if is_package else name.split(".")[:-1]
    # Imports for type checkers only (`if TYPE_CHECKING:`) are no runtime dependency.
    typing_only = {id(n) for node in ast.walk(tree) if isinstance(node, ast.If)
                   and ast.unparse(node.test).endswith("TYPE_CHECKING")
                   for stmt in node.body for n in ast.walk(stmt)}
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, [], node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            names = [a.name for a in node.names]
            # "from . import driver" imports the module taichi_grains.<room>.driver.
            subs = [f"{target}.{n}" for n in names if (PACKAGE.parent / f"{target}.{n}"
                                                       .replace(".", "/")).with_suffix(".py")
                    .exists() or (PACKAGE.parent / f"{target}.{n}".replace(".", "/")).is_dir()]
            if subs:
                for sub in subs:
                    yield sub, [], node.lineno
            else:
                yield target, names, node.lineno


ALL = dict(modules())


def test_every_room_is_known():
    unknown = {room_of(n) for n in ALL} - set(MAY_IMPORT) - {"root"}
    assert not unknown, f"rooms missing from MAY_IMPORT and docs/architecture.md: {unknown}"


@pytest.mark.parametrize("name", sorted(ALL))
def test_rooms_import_only_the_rooms_below_them(name):
    room = room_of(name)
    if room == "root":
        return
    bad = []
    for target, _, line in imports_of(name, ALL[name]):
        if not target.startswith(ROOT + ".") or target in (ROOT,):
            continue
        other = room_of(target)
        if other not in MAY_IMPORT[room]:
            bad.append(f"line {line}: {target} ({other})")
    assert not bad, f"{name} ({room}) imports rooms it may not: {bad}"


@pytest.mark.parametrize("name", sorted(ALL))
def test_no_module_takes_another_modules_private_names(name):
    bad = []
    for target, names, line in imports_of(name, ALL[name]):
        if target.startswith(ROOT):
            bad += [f"line {line}: {target}.{n}" for n in names
                    if n.startswith("_") and not n.startswith("__")]
    assert not bad, f"{name} imports private names: {bad}"


@pytest.mark.parametrize("name", sorted(ALL))
def test_only_the_engine_imports_taichi(name):
    if room_of(name) == "engine":
        return
    taichi = [line for target, _, line in imports_of(name, ALL[name])
              if target == "taichi" or target.startswith("taichi.")]
    assert not taichi, f"{name} imports taichi at lines {taichi}"


def test_no_import_circles():
    graph = {}
    for name, path in ALL.items():
        graph[name] = {t for t, _, _ in imports_of(name, path)
                       if t in ALL and t != ROOT and t != name}
    graph.pop(ROOT, None)
    # A package's __init__ re-exports its modules: an edge into the package is an edge to the
    # facade, not to each module, so packages are leaves here.
    packages = {n for n, p in ALL.items() if p.name == "__init__.py"}
    for pkg in packages:
        graph[pkg] = set()
    state: dict = {}
    cycle: list = []

    def visit(node, stack):
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                cycle.append(stack[stack.index(nxt):] + [nxt] if nxt in stack else [node, nxt])
            elif nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert not cycle, f"import circles: {cycle[:3]}"


def test_modules_and_functions_stay_short():
    too_long = []
    for name, path in ALL.items():
        source = path.read_text()
        lines = source.count("\n")
        if lines > 600 and name not in ALLOWED_LONG:
            too_long.append(f"{name}: {lines} lines")
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                key = f"{name}.{node.name}"
                if length > 120 and key not in ALLOWED_LONG:
                    too_long.append(f"{key}: {length} lines")
    assert not too_long, f"over the limits of docs/architecture.md: {too_long}"
