"""Dependency direction: relief is the base; datagen and train build on it and never on each
other; the numeric core, the formats and datagen's pure modules load neither torch nor bpy."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# package -> packages its modules must never import
FORBIDDEN = {"relief": ("datagen", "train", "bpy"), "train": ("datagen", "bpy"), "datagen": ("train",)}


@pytest.mark.parametrize("module", [
    "relief.core", "relief.mesh", "relief.shards", "relief.manifest", "relief.model", "relief.sheets", "relief.exr",
    "relief.cli.from_depth", "datagen", "datagen.cli", "datagen.sampling", "datagen.recipe", "datagen.lights",
    "datagen.poses", "datagen.build", "datagen.preview", "datagen.scene", "datagen.cameras",
])
def test_light_modules_do_not_load_torch_or_bpy(module):
    code = f"import sys, {module}; heavy = [m for m in ('torch', 'bpy') if m in sys.modules]; print(heavy); sys.exit(bool(heavy))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, f"{module} loads {result.stdout.strip()} {result.stderr}"


def _imported(path: Path) -> set[str]:
    """Top-level package names a module imports, wherever in the file (inside functions too)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_module_imports_upward_or_sideways(package):
    offenders = []
    for path in sorted((ROOT / package).rglob("*.py")):
        bad = _imported(path) & set(FORBIDDEN[package])
        if bad:
            offenders.append(f"{path.relative_to(ROOT)} imports {', '.join(sorted(bad))}")
    assert not offenders, offenders


def test_train_runs_without_datagen_installed():
    # Hide the datagen package entirely, as on a training machine that only has relief and train.
    code = ("import sys, importlib.abc\n"
            "class Block(importlib.abc.MetaPathFinder):\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            "        if name == 'datagen' or name.startswith('datagen.'):\n"
            "            raise ImportError('datagen is not installed here')\n"
            "sys.meta_path.insert(0, Block())\n"
            "import train.cli, train.trainer, train.data, train.target_figure, relief.cli.evaluate, relief.cli.predict\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 0, result.stderr


def test_only_the_blender_module_imports_bpy():
    users = [path.relative_to(ROOT).as_posix() for package in FORBIDDEN for path in sorted((ROOT / package).rglob("*.py"))
             if "bpy" in _imported(path) or "mathutils" in _imported(path)]
    assert users == ["datagen/blender.py"]
