"""The layer order of DESIGN.md, checked: a module never imports a higher layer.

Lowest first: errors, _numba -> config, cache, io, resources -> geometry -> physics ->
dynamics -> assemble (a case's meshes) -> run -> sweep -> analysis, validation -> cli. io knows arrays
and files, never physics. Every import counts, also those inside functions.
"""
import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "vwsim"
LAYERS = {
    "__init__": 0, "errors": 0, "_numba": 0,
    "config": 1, "cache": 1, "io": 1, "resources": 1, "provenance": 1, "reference": 1,
    "geometry": 2, "physics": 3, "dynamics": 4, "assemble": 5,
    "run": 6, "sweep": 7, "analysis": 8, "validation": 8, "cli": 9, "__main__": 9,
}


def layer(module: str) -> int | None:
    parts = module.split(".")
    if parts[0] != "vwsim":
        return None
    return 0 if len(parts) == 1 else LAYERS[parts[1]]


def imports(path: Path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.lineno, node.module
        elif isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name


MODULES = sorted(PACKAGE.rglob("*.py"))


def test_every_module_has_a_layer():
    for path in MODULES:
        name = path.relative_to(PACKAGE).parts[0].removesuffix(".py")
        assert name in LAYERS, f"vwsim/{path.relative_to(PACKAGE)}: no layer (add it to LAYERS and DESIGN.md)"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_imports_a_higher_layer(path):
    me = LAYERS[path.relative_to(PACKAGE).parts[0].removesuffix(".py")]
    bad = [f"line {line}: {mod} (layer {layer(mod)})" for line, mod in imports(path)
           if layer(mod) is not None and layer(mod) > me]
    assert not bad, f"vwsim/{path.relative_to(PACKAGE)} (layer {me}) imports upward: " + "; ".join(bad)


def test_the_check_sees_an_upward_import(tmp_path):
    """The walk finds imports inside functions (a test that cannot fail proves nothing)."""
    f = tmp_path / "m.py"
    f.write_text("def f():\n    from vwsim.dynamics.simulation import Simulation\n")
    assert [m for _, m in imports(f)] == ["vwsim.dynamics.simulation"] and layer("vwsim.dynamics.x") == 4


# --- private names stay in their own file ----------------------------------------------------

def private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def private_uses(path: Path):
    """(line, module, name) for each underscore name taken from another vwsim module: imported
    by name (``from vwsim.x import _y``) or read off an imported module (``vwsim.x._y``, ``m._y``
    after ``from vwsim import x as m`` or ``import vwsim.x as m``)."""
    tree = ast.parse(path.read_text())
    modules = {}  # local name -> the vwsim module it is bound to
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 and layer(node.module) is not None:
            for alias in node.names:
                if private(alias.name):
                    yield node.lineno, node.module, alias.name
                else:
                    modules[alias.asname or alias.name] = f"{node.module}.{alias.name}"
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.asname and layer(alias.name) is not None:
                    modules[alias.asname] = alias.name
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and private(node.attr):
            target = ast.unparse(node.value)
            module = modules.get(target, target if target.startswith("vwsim.") else None)
            if module is not None:
                yield node.lineno, module, node.attr


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_uses_another_modules_private_names(path):
    me = str(path.relative_to(PACKAGE))
    bad = [f"line {line}: {module}.{name}" for line, module, name in private_uses(path)]
    assert not bad, (f"vwsim/{me} uses private names of other modules (make them public there, without "
                     "the underscore): " + "; ".join(bad))


def test_the_check_sees_a_private_import(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("from vwsim.physics.area import _x\nimport vwsim.geometry.flips as fl\n\n\ndef f():\n"
                 "    return fl._y, vwsim.physics.bending._z\n")
    assert sorted(n for _, _, n in private_uses(f)) == ["_x", "_y", "_z"]
