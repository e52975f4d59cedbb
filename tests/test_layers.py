"""Every import between marlax's packages runs down the layers (docs/architecture.md, "Layers").

Each module under ``marlax/`` is parsed with ``ast``; every ``import`` and ``from ... import``
in it counts, at module level and inside functions alike (a function-level import is still
an arrow, only a later one). A module may import its own package and any package on a lower
layer, never one on a higher layer.
"""

from __future__ import annotations

import ast
import pathlib

import marlax

# Lowest first; the same order as docs/architecture.md. The entries are the top-level modules
# and subpackages of marlax (``marlax`` itself, the package's front door, is above them all).
LAYERS = (
    "errors",
    "files",
    "fields",
    "registry",
    "backend",
    "hostflags",
    "envs",
    "sharing",
    "networks",
    "algos",
    "curriculum",
    "experiment",
    "policy",
    "analysis",
    "studies",
    "interop",
    "deploy",
    "cli",
)
TOP = "marlax"
PACKAGE = pathlib.Path(marlax.__file__).parent


def room(module: str) -> str | None:
    """The layer entry ``module`` belongs to (``None`` outside marlax)."""
    parts = module.split(".")
    if parts[0] != "marlax":
        return None
    return parts[1] if len(parts) > 1 else TOP


def rank(name: str) -> int:
    return len(LAYERS) if name == TOP else LAYERS.index(name)


def module_name(path: pathlib.Path) -> tuple[str, bool]:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    package = parts[-1] == "__init__"
    return ".".join(parts[:-1] if package else parts), package


def imports(path: pathlib.Path) -> list[tuple[int, str]]:
    """``[(line, imported module)]`` of every import statement in ``path``, at any depth."""
    module, package = module_name(path)
    here = module.split(".") if package else module.split(".")[:-1]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(here[: len(here) - node.level + 1] + ([base] if base else []))
            if base == "marlax":  # from marlax import policy: each name is a module
                out += [(node.lineno, f"marlax.{alias.name}") for alias in node.names]
            else:
                out.append((node.lineno, base))
    return out


def arrows() -> list[tuple[str, int, str, str, str]]:
    """``[(module, line, imported, from layer, to layer)]`` between different layer entries."""
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module, _ = module_name(path)
        source = room(module)
        for line, target in imports(path):
            if target == "marlax":  # `import marlax` (e.g. for __version__): every import loads it anyway
                continue
            dest = room(target)
            if dest is not None and dest != source:
                out.append((module, line, target, source, dest))
    return out


def test_every_package_has_a_layer():
    names = {p.stem for p in PACKAGE.glob("*.py") if p.stem != "__init__"}
    names |= {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists()}
    assert sorted(names - set(LAYERS)) == [], "add the new package to LAYERS and docs/architecture.md"


def test_imports_run_down_the_layers():
    upward = [
        f"{module}:{line} imports {target} ({source} -> {dest})"
        for module, line, target, source, dest in arrows()
        if rank(source) < rank(dest)
    ]
    assert upward == []


def test_the_walk_sees_function_level_and_package_imports():
    probe = PACKAGE / "envs" / "core.py"
    found = {target for _, target in imports(probe)}
    assert "marlax.errors" in found
    cli = {target for _, target in imports(PACKAGE / "cli.py")}
    assert "marlax.policy" in cli  # `from marlax import policy`, inside a command's function


def test_the_documented_order_is_the_tested_one():
    text = (PACKAGE.parent / "docs" / "architecture.md").read_text()
    line = next(line for line in text.splitlines() if line.startswith("Layers, lowest first:"))
    assert [name.strip(" `.") for name in line.split(":", 1)[1].split(",")] == list(LAYERS)
