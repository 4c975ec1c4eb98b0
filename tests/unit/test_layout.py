"""The package's layering, read from the source: which modules may import which.

- ``ivr_pin.runs`` (the experiments, the writers and the command line) imports the library; no
  module of the library imports ``ivr_pin.runs``.
- Only ``ivr_pin.sim`` imports MuJoCo (and the world's benchmark, whose baseline is a bare
  ``mj_step``); vision and control import neither MuJoCo nor ``ivr_pin.sim``, so they run
  unchanged on a real robot.

Imports are read with :mod:`ast`, so an import inside a function or under ``TYPE_CHECKING``
counts as well as one at the top of a module.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "ivr_pin"
MODULES = sorted(PACKAGE.rglob("*.py"))


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(path: Path, name: str | None = None) -> set[str]:
    """Every module that ``path`` (the module ``name``) imports, relative imports resolved."""
    name = module_name(path) if name is None else name
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join([*base, node.module] if node.module else base)
            else:
                module = node.module or ""
            found.add(module)
            # `from ivr_pin import runs` imports the subpackage itself
            found.update(f"{module}.{alias.name}" for alias in node.names)
    return found


def within(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def test_the_package_is_found() -> None:
    names = {module_name(path) for path in MODULES}
    assert {"ivr_pin", "ivr_pin.model", "ivr_pin.runs", "ivr_pin.sim", "ivr_pin.vision"} <= names


@pytest.mark.parametrize("path", MODULES, ids=module_name)
def test_no_library_module_imports_the_runs(path: Path) -> None:
    if within(module_name(path), "ivr_pin.runs"):
        return
    offending = sorted(m for m in imported(path) if within(m, "ivr_pin.runs"))
    assert not offending, f"{module_name(path)} (library) imports {offending}"


MUJOCO_ALLOWED = {"ivr_pin.runs.benchmarks.world"}


@pytest.mark.parametrize("path", MODULES, ids=module_name)
def test_only_the_world_imports_mujoco(path: Path) -> None:
    name = module_name(path)
    if within(name, "ivr_pin.sim") or name in MUJOCO_ALLOWED:
        return
    offending = sorted(m for m in imported(path) if within(m, "mujoco"))
    assert not offending, f"{name} imports {offending}"


@pytest.mark.parametrize("path", MODULES, ids=module_name)
def test_vision_and_control_never_import_the_world(path: Path) -> None:
    name = module_name(path)
    if not (within(name, "ivr_pin.vision") or within(name, "ivr_pin.control")):
        return
    offending = sorted(m for m in imported(path) if within(m, "ivr_pin.sim"))
    assert not offending, f"{name} imports {offending}"


def test_the_checker_sees_a_forbidden_import(tmp_path: Path) -> None:
    source = tmp_path / "probe.py"
    source.write_text(
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n"
        "    from ivr_pin.runs.track import run_tracking\n"
        "def f() -> None:\n"
        "    import mujoco\n"
        "    from ivr_pin import runs\n"
        "    from ..sim import World\n"
    )
    found = imported(source, "ivr_pin.vision.probe")
    assert {"ivr_pin.runs.track", "mujoco", "ivr_pin.runs", "ivr_pin.sim"} <= found
