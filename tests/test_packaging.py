"""What ptlum installs: one import name, its layers, its data files, and the layer rule."""

from __future__ import annotations

import ast
import fnmatch
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import ptlum

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
SETUPTOOLS = PYPROJECT["tool"]["setuptools"]


def _tracked(folder: str) -> list[Path]:
    out = subprocess.run(["git", "ls-files", folder], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout.split()
    return [ROOT / name for name in out]


def _package_folders() -> dict[str, Path]:
    """Every package the mapping implies: each folder with an __init__.py under a mapped
    folder (the mapped folders are siblings, none inside another)."""
    found = {}
    for name, folder in SETUPTOOLS["package-dir"].items():
        for init in (ROOT / folder).rglob("__init__.py"):
            relative = init.parent.relative_to(ROOT / folder)
            found[".".join([name, *relative.parts])] = init.parent
    return found


def test_one_import_name():
    names = set(SETUPTOOLS["packages"]) | set(SETUPTOOLS["package-dir"])
    assert {name.split(".")[0] for name in names} == {"ptlum"}
    assert set(SETUPTOOLS["package-dir"]) == {"ptlum"} | {f"ptlum.{layer}"
                                                          for layer in ptlum.LAYERS}


def test_every_package_folder_is_listed():
    assert set(SETUPTOOLS["packages"]) == set(_package_folders())


def test_package_data_covers_every_data_file():
    data = SETUPTOOLS["package-data"]
    for package, folder in _package_folders().items():
        for path in _tracked(str(folder.relative_to(ROOT))):
            if path.suffix == ".py" or path.parent != folder and (
                    path.parent / "__init__.py").exists():
                continue
            relative = path.relative_to(folder).as_posix()
            assert any(fnmatch.fnmatch(relative, pattern)
                       for pattern in data.get(package, [])), (package, relative)


def test_installed_names(tmp_path):
    # Outside the clone (so the folders are not on sys.path by accident).
    script = ("import importlib.metadata, importlib.util, ptlum, ptlum.experiments.cli\n"
              "print(ptlum.__version__ == importlib.metadata.version('ptlum'))\n"
              "print([n for n in ('plant', 'planner', 'smc', 'fmu', 'experiments')\n"
              "       if importlib.util.find_spec(n) is not None])\n")
    out = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True,
                         text=True, check=True).stdout.split("\n")
    assert out[0] == "True"
    assert out[1] == "[]"


def _package_of(path: Path) -> list[str]:
    """The dotted package a source file belongs to, from the package-dir mapping."""
    for name, folder in SETUPTOOLS["package-dir"].items():
        root = ROOT / folder
        if path.is_relative_to(root):
            return [*name.split("."), *path.parent.relative_to(root).parts]
    raise AssertionError(f"{path} is in no package")


def _imported_layers(path: Path, own: str) -> set[str]:
    """The ptlum layers a module imports, at any depth (function-level imports too), a
    relative import resolved against the module's own package."""
    tree = ast.parse(path.read_text())
    package = _package_of(path)
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level:          # from ..x import y: up level - 1 packages
                base = package[:len(package) - node.level + 1]
                module = ".".join([*base, *([module] if module else [])])
            names = [module] + [f"{module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        for name in names:
            parts = name.split(".")
            if parts[0] == "ptlum" and len(parts) > 1 and parts[1] in ptlum.LAYERS:
                found.add(parts[1])
    found.discard(own)
    return found


@pytest.mark.parametrize("layer", list(ptlum.LAYERS))
def test_layers_point_one_way(layer):
    folder = ROOT / SETUPTOOLS["package-dir"][f"ptlum.{layer}"]
    allowed = set(ptlum.LAYERS[layer])
    for path in folder.rglob("*.py"):
        extra = _imported_layers(path, layer) - allowed
        assert not extra, f"{path.relative_to(ROOT)} imports ptlum.{sorted(extra)[0]}"


def test_the_bottom_imports_no_layer():
    for path in (ROOT / "ptlum").glob("*.py"):
        if path.name != "__main__.py":
            assert not _imported_layers(path, ""), path.name


def test_python_control_loads_only_where_a_system_is_built():
    """Importing python-control takes seconds (scipy.signal, matplotlib); a command that
    only reads a config, plans or checks its input must not pay for it. Building a
    system loads it."""
    script = ("import sys\n"
              "import ptlum.experiments.cli, ptlum.experiments.config, "
              "ptlum.experiments.planning, ptlum.planner, ptlum.plant, ptlum.smc, "
              "ptlum.smc.replan, ptlum.experiments.cosim\n"
              "assert 'control' not in sys.modules, 'imported at start'\n"
              "from ptlum.plant import PlantParams, plant_system\n"
              "plant_system('pendubot', PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267))\n"
              "assert 'control' in sys.modules\n")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
