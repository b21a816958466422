"""Dependency direction: relief is the base; datagen and train build on it and never on each
other; the numeric core, the formats and datagen's pure modules load neither torch nor bpy;
the photo job is a library (relief.pipeline) under two faces, the CLI (relief.cli) and the
web app (relief.serve), which never import each other nor reach into the package from
outside it (tests, benchmarks)."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# package -> packages its modules must never import
FORBIDDEN = {"relief": ("datagen", "train", "bpy"), "train": ("datagen", "bpy"), "datagen": ("train",)}


@pytest.mark.parametrize(
    "module",
    [
        "relief.core",
        "relief.mesh",
        "relief.settings",
        "relief.labels",
        "relief.outputs",
        "relief.export",
        "relief.shards",
        "relief.manifest",
        "relief.model",
        "relief.sheets",
        "relief.exr",
        "relief.cli.from_depth",
        "datagen",
        "datagen.cli",
        "datagen.sampling",
        "datagen.recipe",
        "datagen.lights",
        "datagen.poses",
        "datagen.build",
        "datagen.preview",
        "datagen.scene",
        "datagen.cameras",
    ],
)
def test_light_modules_do_not_load_torch_or_bpy(module):
    code = (f"import sys, {module}; heavy = [m for m in ('torch', 'bpy') if m in sys.modules]; print(heavy); "
            "sys.exit(bool(heavy))")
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


def _imported_modules(path: Path) -> set[str]:
    """Full module names a file imports (``relief.cli.common``, ``relief.pipeline``...)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            names.add(node.module)
    return names


# face -> the faces it must never import
FACES = {"relief/cli": "relief.serve", "relief/serve": "relief.cli"}


@pytest.mark.parametrize("face", sorted(FACES))
def test_the_faces_stand_side_by_side(face):
    forbidden = FACES[face]
    offenders = [f"{path.relative_to(ROOT)} imports {name}" for path in sorted((ROOT / face).rglob("*.py"))
                 for name in sorted(_imported_modules(path)) if name == forbidden or name.startswith(forbidden + ".")]
    assert not offenders, offenders


def test_the_library_does_not_stand_on_a_face():
    # Only the faces themselves may import relief.cli or relief.serve inside the package;
    # train and datagen use the shared CLI conventions (relief.cli.common) as commands too.
    faces = ("relief.cli", "relief.serve")
    offenders = []
    for path in sorted((ROOT / "relief").rglob("*.py")):
        if path.relative_to(ROOT).as_posix().startswith(("relief/cli/", "relief/serve/")):
            continue
        offenders += [f"{path.relative_to(ROOT)} imports {name}" for name in sorted(_imported_modules(path))
                      if name.startswith(faces)]
    assert not offenders, offenders


def test_nothing_outside_the_package_is_shipped_in_it():
    # Test harnesses and experiments measured and left off live outside relief/.
    shipped = {path.relative_to(ROOT).as_posix() for path in (ROOT / "relief").rglob("*.py")}
    assert not {"relief/serve/drive.py", "relief/person_net.py"} & shipped
    users = [path.relative_to(ROOT).as_posix() for path in sorted((ROOT / "relief").rglob("*.py"))
             if "selenium" in _imported(path)]
    assert users == []


def test_train_runs_without_datagen_installed():
    # Hide the datagen package entirely, as on a training machine that only has relief and train.
    code = (
        "import sys, importlib.abc\n"
        "class Block(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'datagen' or name.startswith('datagen.'):\n"
        "            raise ImportError('datagen is not installed here')\n"
        "sys.meta_path.insert(0, Block())\n"
        "import train.cli, train.trainer, train.data, train.target_figure, relief.cli.evaluate, relief.cli.predict\n"
        "import relief.pipeline\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 0, result.stderr


def test_only_the_blender_module_imports_bpy():
    users = [
        path.relative_to(ROOT).as_posix()
        for package in FORBIDDEN
        for path in sorted((ROOT / package).rglob("*.py"))
        if "bpy" in _imported(path) or "mathutils" in _imported(path)
    ]
    assert users == ["datagen/blender.py"]
