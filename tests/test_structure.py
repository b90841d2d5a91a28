"""The package's shape: dependencies run one way, and no package reaches into another's private names."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# Where each installed package's sources live (pyproject.toml's package-dir).
FOLDERS = {"dgmc_drake": ROOT / "dgmc_drake", "dgmc_drake.programs": ROOT / "programs"}
FOLDERS["dgmc_drake.tutorials"] = ROOT / "tutorials"

# The library's layers, lowest first: a module may import only from lower layers (and its own package).
LAYERS = [
    {"limits", "scenes"},
    {"checks", "results"},
    {"lie", "batch"},
    {"mechanics"},
    {"vehicles", "geometry"},
    {"optimization"},
    {"homotopy", "control"},
    {"planning"},
    {"viz"},
    {"cli", "programs", "tutorials"},
]
LEVEL = {name: level for level, names in enumerate(LAYERS) for name in names}


def _sources():
    """(dotted module name, path) of every module of the three installed packages."""
    for package, folder in FOLDERS.items():
        for path in sorted(folder.rglob("*.py")):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            yield ".".join([package, *parts]), path


def _imports(path):
    """(line, dotted name) of every dgmc_drake import, ``from a import b`` giving a.b."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("dgmc_drake"):
            for alias in node.names:
                yield node.lineno, f"{node.module}.{alias.name}"
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("dgmc_drake"):
                    yield node.lineno, alias.name


def _package_of(dotted):
    """The package holding a dotted module or package name (itself for a package)."""
    modules = dict(_sources())
    if dotted in modules and modules[dotted].name == "__init__.py":
        return dotted
    return dotted.rsplit(".", 1)[0]


def test_no_package_uses_another_packages_private_names():
    """A name or module starting with one underscore belongs to the package that holds it: what another
    package needs is made public (or moved) rather than reached into."""
    modules = dict(_sources())
    found = []
    for module, path in modules.items():
        for line, name in _imports(path):
            parts = name.split(".")
            private = next((i for i, p in enumerate(parts) if p.startswith("_") and not p.startswith("__")), None)
            if private is None:
                continue
            owner = ".".join(parts[:private])
            owner = owner if owner in modules and modules[owner].name == "__init__.py" else _package_of(owner)
            if not (module + ".").startswith(owner + "."):
                found.append(f"{path.relative_to(ROOT)}:{line} imports {name}")
    assert not found, "private names used across packages:\n" + "\n".join(found)


def test_the_library_imports_run_one_way():
    """lie ← mechanics ← vehicles ← optimization ← homotopy/control ← planning ← viz ← cli, programs and
    tutorials (`LAYERS`): no module imports from its own layer's siblings or from above."""
    found, seen = [], set()
    for module, path in _sources():
        parts = module.split(".")
        top = parts[1] if len(parts) > 1 else None
        if top is None:
            continue
        seen.add(top)
        assert top in LEVEL, f"{top} has no layer in LAYERS"
        for line, name in _imports(path):
            target = name.split(".")[1] if name.count(".") else None
            if target is None or target == top or target not in LEVEL:
                continue
            if LEVEL[target] >= LEVEL[top] and not (top in LAYERS[-1] and target in LAYERS[-1]):
                found.append(f"{path.relative_to(ROOT)}:{line} ({top}) imports {name} ({target})")
    assert {"lie", "mechanics", "vehicles", "optimization", "planning", "programs", "tutorials"} <= seen
    assert not found, "imports against the layers:\n" + "\n".join(found)
