"""packaging: a built wheel maps networks/ and losses/ under pointstyle/ and ships the demo data.

The wheel is built from a copy of the source tree in a temporary folder, so the
build leaves no ``build/`` or ``*.egg-info`` behind in the working tree that
other people are editing.
"""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
IGNORE = shutil.ignore_patterns(".git", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache",
                                ".hypothesis", "tests", "benchmarks", "examples", ".ci", "*.pyc")

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(importlib.util.find_spec("build") is None, reason="the 'build' package is not installed"),
]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    shutil.copytree(ROOT, src, ignore=IGNORE)
    out = tmp / "dist"
    # --skip-dependency-check: setuptools >= 70.1 builds wheels itself; the `wheel` package that
    # [build-system] requires may be absent when building without isolation
    proc = subprocess.run([sys.executable, "-m", "build", "--wheel", "--no-isolation", "--skip-dependency-check",
                           "--outdir", str(out)], cwd=src, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    wheels = list(out.glob("pointstyle-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory) -> Path:
    """The wheel installed (no dependencies) into a folder of its own: what ``pip install`` puts in site-packages."""
    target = tmp_path_factory.mktemp("installed") / "site"
    proc = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-compile", "--quiet",
                           "--target", str(target), str(wheel)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return target


@pytest.fixture(scope="module")
def names(wheel) -> list[str]:
    with zipfile.ZipFile(wheel) as zf:
        return zf.namelist()


def test_networks_and_losses_are_namespaced(names):
    for folder in ("networks", "losses"):
        modules = sorted(p.name for p in (ROOT / folder).glob("*.py"))
        assert "__init__.py" in modules
        for m in modules:
            assert f"pointstyle/{folder}/{m}" in names, f"pointstyle/{folder}/{m} missing from the wheel"


def test_no_top_level_networks_or_losses(names):
    tops = {n.split("/")[0] for n in names}
    assert "networks" not in tops and "losses" not in tops
    assert {t for t in tops if not t.endswith(".dist-info")} == {"pointstyle"}


def test_demo_data_shipped(names):
    assert "pointstyle/data/demo_content.ply" in names
    assert "pointstyle/data/demo_style.png" in names


def test_trained_weights_shipped(names):
    """The default network's trained weights (and pointnet-mw's) travel inside the wheel, cards and heads too."""
    for net in ("local", "pointnet-mw"):
        for suffix in (".pt", ".heads.pt", ".json"):
            assert f"pointstyle/networks/weights/{net}{suffix}" in names


def test_every_source_module_is_shipped(names):
    """Every module of every package folder (one with ``__init__.py``) under pointstyle/ is in the wheel."""
    missing = []
    for init in (ROOT / "pointstyle").rglob("__init__.py"):
        pkg = init.parent
        if "__pycache__" in pkg.parts:
            continue
        for py in pkg.glob("*.py"):
            rel = py.relative_to(ROOT).as_posix()
            if rel not in names:
                missing.append(rel)
    assert not missing, f"modules missing from the wheel: {missing}"


def test_metadata_and_entry_point(wheel, names):
    import pointstyle

    with zipfile.ZipFile(wheel) as zf:
        info = next(n for n in names if n.endswith(".dist-info/METADATA"))
        meta = zf.read(info).decode()
        eps = zf.read(next(n for n in names if n.endswith(".dist-info/entry_points.txt"))).decode()
        top = zf.read(next(n for n in names if n.endswith(".dist-info/top_level.txt"))).decode().split()
    assert f"Version: {pointstyle.__version__}" in meta
    assert "pointstyle = pointstyle.apps.cli:main" in eps
    assert top == ["pointstyle"]


def test_installed_wheel_imports_its_subpackages(installed, tmp_path):
    target = installed
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]);"
        "import pointstyle, pointstyle.networks as n, pointstyle.losses as l;"
        "from importlib import resources;"
        "assert (resources.files('pointstyle') / 'data' / 'demo_style.png').is_file();"
        "print(pointstyle.__file__); print(n.__file__); print(l.__file__); print(n.available())"
    )
    run = subprocess.run([sys.executable, "-c", code, str(target)], capture_output=True, text=True, timeout=300,
                         cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-3000:]
    files = run.stdout.splitlines()
    for f in files[:3]:
        assert Path(f).resolve().is_relative_to(target.resolve()), f"imported {f}, not from the wheel"
    assert "local" in files[3]


def test_viewer_assets_shipped(names):
    """``pointstyle view`` inlines these into every page: three.js (vendored, with its licence) and the page's own."""
    for f in ("page.html", "view.js", "three/three.module.min.js", "three/OrbitControls.js", "three/LICENSE",
              "three/README.md"):
        assert f"pointstyle/apps/viewer/{f}" in names, f"pointstyle/apps/viewer/{f} missing from the wheel"


def test_installed_wheel_writes_a_viewer_page(installed, tmp_path):
    """The page is made from the installed package's files, not the source tree's."""
    target = installed
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]);"
        "import numpy as np; from pointstyle.apps import view;"
        "xyz = np.random.default_rng(0).normal(size=(200, 3));"
        "print(view.__file__); print(len(view.page(xyz).html))"
    )
    run = subprocess.run([sys.executable, "-c", code, str(target)], capture_output=True, text=True, timeout=300,
                         cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-3000:]
    where, size = run.stdout.split()
    assert Path(where).resolve().is_relative_to(target.resolve())
    assert int(size) > (ROOT / "pointstyle/apps/viewer/three/three.module.min.js").stat().st_size
