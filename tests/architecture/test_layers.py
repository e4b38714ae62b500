"""The layers of ``armd/`` import only downwards: an AST scan of every module's imports.

A layer may import itself and the layers listed below it; the top-level modules (``spec``,
``errors`` at the bottom; ``arm``, ``client`` as facades) have their own places in the order.
Imports under ``if TYPE_CHECKING:`` count too: a type seen from the wrong floor is still a cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "armd"

# Each layer and the layers it may import (besides itself). The order is the data flow, bottom up.
ALLOWED: dict[str, set[str]] = {
    "errors": set(),
    "spec": {"errors"},
    "kinematics": {"errors", "spec"},
    "dynamixel": {"errors", "spec"},
    "description": {"errors", "spec", "kinematics", "dynamixel", "collision"},  # the import surveys its model
    "collision": {"errors", "spec", "kinematics"},
    "ik": {"errors", "spec", "kinematics", "collision"},
    "arm": {"errors", "spec", "description", "kinematics", "ik"},
    "motion": {"errors", "spec", "kinematics", "collision", "ik", "arm"},
    "hal": {"errors", "spec", "dynamixel"},
    "sim": {"errors", "spec", "dynamixel", "kinematics"},  # the load model uses the arm's FK
    "control": {"errors", "spec", "kinematics", "collision", "ik", "arm", "motion", "hal", "dynamixel"},
    "rpc": {  # params read run-time obstacles with the config's own shape reader (description)
        "errors", "spec", "description", "kinematics", "collision", "ik", "arm", "motion", "control", "hal",
    },
    "client": {"errors", "rpc"},
    "service": {"errors", "spec", "description", "arm", "control", "hal", "sim", "rpc", "dynamixel"},
    "cli": {
        "errors", "spec", "description", "kinematics", "collision", "ik", "arm", "motion", "control",
        "dynamixel", "hal", "sim", "rpc", "client", "service",
    },
}


def layer_of(module: str) -> str | None:
    """The layer of a dotted ``armd`` module name (``armd.rpc.server`` → ``rpc``), None for ``armd`` itself."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "armd" else None


def imported_modules(path: Path) -> set[str]:
    """Every ``armd`` module a file imports, wherever the import statement stands."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names if alias.name.startswith("armd"))
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("armd"):
            if node.module == "armd":
                found.update(f"armd.{alias.name}" for alias in node.names)
            else:
                found.add(node.module)
    return found


def own_layer(path: Path, package: Path = PACKAGE) -> str:
    """The layer a file belongs to: its package under ``armd/``, or its own name at the top."""
    relative = path.relative_to(package)
    return relative.parts[0] if len(relative.parts) > 1 else relative.stem


def module_files() -> list[Path]:
    """Every module of the package but the top-level ``__init__`` and ``__main__`` (which may import anything)."""
    return sorted(p for p in PACKAGE.rglob("*.py") if own_layer(p) not in {"__init__", "__main__"})


def upward_imports(path: Path, package: Path = PACKAGE) -> list[str]:
    """The imports in ``path`` that reach a layer its own layer may not import."""
    layer = own_layer(path, package)
    allowed = ALLOWED[layer] | {layer}
    bad = []
    for module in sorted(imported_modules(path)):
        target = layer_of(module)
        if target is not None and target in ALLOWED and target not in allowed:
            bad.append(f"{module} ({target})")
    return bad


def test_every_layer_is_listed() -> None:
    layers = {own_layer(p) for p in module_files()}
    assert layers <= set(ALLOWED), sorted(layers - set(ALLOWED))


@pytest.mark.parametrize("path", module_files(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_imports_a_layer_above_it(path: Path) -> None:
    assert upward_imports(path) == []


def test_the_scan_sees_an_upward_import(tmp_path: Path) -> None:
    """The scan itself can fail: a kinematics module importing the controller is caught."""
    fake = tmp_path / "armd" / "kinematics" / "bad.py"
    fake.parent.mkdir(parents=True)
    fake.write_text("from __future__ import annotations\nif True:\n    from armd.control.loop import Loop\n")
    assert upward_imports(fake, tmp_path / "armd") == ["armd.control.loop (control)"]


def test_at_most_six_top_level_modules() -> None:
    assert len(list(PACKAGE.glob("*.py"))) <= 6
