"""Dependency direction: the numeric core and the shard format load neither torch nor bpy."""

import subprocess
import sys

import pytest


@pytest.mark.parametrize("module", [
    "relief.core", "relief.mesh", "relief.cli.from_depth", "datagen", "relief.shards", "datagen.cli",
    "datagen.sampling", "datagen.recipe", "datagen.lights", "datagen.poses", "datagen.build", "datagen.preview",
])
def test_light_modules_do_not_load_torch_or_bpy(module):
    code = f"import sys, {module}; heavy = [m for m in ('torch', 'bpy') if m in sys.modules]; print(heavy); sys.exit(bool(heavy))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, f"{module} loads {result.stdout.strip()} {result.stderr}"


def test_relief_never_imports_train_or_bpy():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "relief"
    for path in root.rglob("*.py"):
        text = path.read_text()
        for forbidden in ("import train", "from train", "import bpy"):
            assert forbidden not in text, f"{path} contains {forbidden!r}"
