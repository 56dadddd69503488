"""The dependency direction of the packages, read statically from the source (``ast``).

robots ← wbc ← learning ← {sessions, server, web}; ``wbc`` never imports ``learning``;
nothing imports ``server`` but ``server`` itself (and the tests, and ``experiments``,
which sits beside the product); ``experiments`` is imported by no product module except
the CLI's ``experiment``/``bench`` commands and the ``experiment`` job kind; no product
module imports, or reaches into, a private (``_name``) of another module.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PRODUCT = ("robots", "wbc", "learning", "sessions", "server", "web")
PACKAGES = (*PRODUCT, "experiments")

#: package -> the other packages it may import
ALLOWED: dict[str, set[str]] = {
    "robots": set(),
    "wbc": {"robots"},
    "learning": {"wbc", "robots"},
    "sessions": {"learning", "wbc", "robots"},
    "web": {"sessions", "learning", "wbc", "robots"},
    "server": {"web", "sessions", "learning", "wbc", "robots"},
    "experiments": set(PRODUCT),
}

#: the only functions of the product that import ``experiments`` (module, function)
EXPERIMENT_ENTRY_POINTS = {
    ("server.cli", "_bench"),
    ("server.cli", "run_experiment"),
    ("server.cli", "_experiment"),
    ("server.tasks", "run_experiment"),
    ("server.tasks", "check_experiment"),
    ("server.tasks", "experiment_params_schema"),
}

#: private-looking names that are public API (``collections.namedtuple``'s methods,
#: ``os._exit``)
PUBLIC_UNDERSCORE = {"_replace", "_asdict", "_fields", "_make", "_field_defaults", "_exit"}

#: private modules of other distributions that the product imports on purpose. The
#: constraint types of scikit-learn's ``_parameter_constraints`` (``Interval``,
#: ``StrOptions``) exist only there (scikit-learn issue 28963: private, may change
#: without deprecation); constraints.txt pins the tested release.
THIRD_PARTY_PRIVATE = {"sklearn.utils._param_validation"}


@dataclass(frozen=True)
class Import:
    """One import statement: where it is and what it names."""

    module: str  # importing module, dotted
    line: int
    target: str  # imported module, dotted (absolute)
    names: tuple[str, ...]  # names taken from ``target`` (empty for ``import target``)
    function: str | None  # the top-level function or method around it, if any


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def source_files(packages=PACKAGES) -> list[Path]:
    return sorted(p for pkg in packages for p in (ROOT / pkg).rglob("*.py"))


def imports(path: Path) -> list[Import]:
    """Every import of ``path``, relative ones resolved, with its enclosing function."""
    module = module_name(path)
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    tree = ast.parse(path.read_text(), str(path))
    found: list[Import] = []

    def visit(node: ast.AST, function: str | None) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                visit(child, function or child.name)
                continue
            if isinstance(child, ast.Import):
                for alias in child.names:
                    found.append(Import(module, child.lineno, alias.name, (), function))
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package[: len(package) - (child.level - 1)]
                    target = ".".join(base + ([child.module] if child.module else []))
                else:
                    target = child.module or ""
                names = tuple(a.name for a in child.names)
                found.append(Import(module, child.lineno, target, names, function))
            visit(child, function)

    visit(tree, None)
    return found


def top(name: str) -> str:
    return name.split(".")[0]


def test_the_scan_sees_the_known_edges():
    # The scan itself: it must find imports that are known to be there, or every test
    # below would pass on an empty list.
    edges = {(top(i.module), top(i.target)) for p in source_files() for i in imports(p)}
    assert {("wbc", "robots"), ("learning", "wbc"), ("server", "sessions")} <= edges
    cli = [i for i in imports(ROOT / "server" / "cli.py") if top(i.target) == "experiments"]
    assert {i.function for i in cli} == {"_bench", "run_experiment", "_experiment"}


@pytest.mark.parametrize("package", PACKAGES)
def test_packages_import_only_the_layers_below(package):
    wrong = [
        f"{i.module}:{i.line} imports {i.target}"
        for p in source_files((package,))
        for i in imports(p)
        if top(i.target) in PACKAGES
        and top(i.target) != package
        and top(i.target) not in ALLOWED[package]
        and not (
            top(i.target) == "experiments" and (i.module, i.function) in EXPERIMENT_ENTRY_POINTS
        )
    ]
    assert wrong == []


def test_wbc_never_imports_learning_and_nothing_imports_server():
    wrong = [
        f"{i.module}:{i.line} imports {i.target}"
        for p in source_files()
        for i in imports(p)
        if (top(i.module) == "wbc" and top(i.target) == "learning")
        or (top(i.target) == "server" and top(i.module) not in {"server", "experiments"})
    ]
    assert wrong == []


def test_experiments_only_from_the_cli_and_the_job_kind():
    users = {
        (i.module, i.function)
        for p in source_files(PRODUCT)
        for i in imports(p)
        if top(i.target) == "experiments"
    }
    assert users <= EXPERIMENT_ENTRY_POINTS
    # lazily: a module-level import would load the research code with the CLI
    assert all(function is not None for _, function in users)


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__") and name not in PUBLIC_UNDERSCORE


def test_no_product_module_imports_a_private_name_of_another():
    wrong = []
    for p in source_files(PRODUCT):
        for i in imports(p):
            names = i.names or (i.target.split(".")[-1],)
            wrong += [f"{i.module}:{i.line} {i.target}.{n}" for n in names if _private(n)]
            wrong += [
                f"{i.module}:{i.line} {i.target}"
                for part in i.target.split(".")[1:]
                if _private(part) and i.target not in THIRD_PARTY_PRIVATE
            ]
    assert wrong == []


def private_attribute_uses(source: str, module: str) -> list[str]:
    """``x._name`` where ``x`` is not ``self``/``cls`` and ``_name`` is not defined in
    ``source`` (no def, class, assignment, argument or import of that name there)."""
    tree = ast.parse(source, module)
    defined: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            defined.add(node.name)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, (ast.Store, ast.Del)):
            defined.add(node.attr)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            defined.add(node.id)
        elif isinstance(node, ast.arg):
            defined.add(node.arg)
        elif isinstance(node, ast.alias):
            defined.add(node.asname or node.name.split(".")[0])
    uses = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Attribute) and _private(node.attr)):
            continue
        owner = node.value
        own = isinstance(owner, ast.Name) and owner.id in {"self", "cls"}
        own |= isinstance(owner, ast.Call) and ast.unparse(owner.func) == "super"
        if not own and node.attr not in defined:
            uses.append(f"{module}:{node.lineno} {ast.unparse(node)}")
    return uses


def test_private_attribute_scan_flags_a_foreign_private():
    # the detector on known cases, so that the tree-wide test cannot pass vacuously
    source = (
        "class A:\n"
        "    def __init__(self):\n"
        "        self._own = 1\n"
        "    def f(self, store, other):\n"
        "        return self._own, other._own, store._tx, super()._base, p._replace()\n"
    )
    assert private_attribute_uses(source, "probe") == ["probe:5 store._tx"]


def test_no_product_module_reaches_into_a_private_attribute_of_another():
    wrong = [
        u
        for p in source_files(PRODUCT)
        for u in private_attribute_uses(p.read_text(), module_name(p))
    ]
    assert wrong == []
