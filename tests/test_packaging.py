"""The install declares every template folder and builds without setuptools warnings: setuptools
warns ("Package would be ignored") about a folder that holds package data but is not listed in
``packages``, and ("Editable installation") on an editable install whose packages do not all sit
under one folder; the wheel must carry every template."""

import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# setuptools' warnings: a *Warning class name, or the "!!" banner around its long notices
WARNING = re.compile(r"\b[A-Z]\w*Warning\b|^\s*!!\s*$|would be ignored", re.M)


def test_every_template_folder_is_a_declared_package_with_its_files():
    tool = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]
    packages = set(tool["setuptools"]["packages"])
    data = tool["setuptools"]["package-data"]
    templates = ROOT / "site_templates"
    for folder in [templates, *(p for p in templates.rglob("*") if p.is_dir())]:
        if folder.name == "__pycache__":
            continue
        package = ".".join(["coopws.site_templates", *folder.relative_to(templates).parts])
        assert package in packages, f"{package} is not in [tool.setuptools] packages"
        for file in folder.iterdir():
            if file.is_file() and file.suffix != ".py":
                globs = data.get(package, [])
                assert any(file.match(g) for g in globs), f"{file} not in {package}'s package-data"


def _source_copy(tmp_path: Path) -> Path:
    """The project's install inputs copied (building in place would leave build/ in the checkout),
    coopws/site_templates kept as the symlink it is."""
    source = tmp_path / "src"
    shutil.copytree(
        ROOT / "coopws",
        source / "coopws",
        symlinks=True,
        ignore=shutil.ignore_patterns("__pycache__"),
    )
    shutil.copytree(ROOT / "site_templates", source / "site_templates")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, source / name)
    return source


@pytest.mark.slow
def test_the_wheel_builds_without_warnings_and_ships_the_templates(tmp_path):
    """A non-editable install renders the site too: site_templates/ goes into the wheel; and the
    build backend's verbose output (what ``pip -v`` shows) has no setuptools warning."""
    source = _source_copy(tmp_path)
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(source), "--no-deps", "-v", "-w", str(tmp_path)],
        check=True,
        capture_output=True,
        text=True,
    )
    backend = [ln for ln in (build.stdout + build.stderr).splitlines() if "Location" not in ln]
    warnings = [ln for ln in backend if WARNING.search(ln)]
    assert not warnings, warnings
    (wheel,) = tmp_path.glob("coopws-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    templates = [
        p.relative_to(ROOT / "site_templates").as_posix()
        for p in (ROOT / "site_templates").rglob("*")
        if p.is_file() and "__pycache__" not in p.parts
    ]
    assert len(templates) >= 10
    missing = [t for t in templates if f"coopws/site_templates/{t}" not in names]
    assert not missing


@pytest.mark.slow
def test_the_editable_install_prints_no_warning(tmp_path):
    """``make install``'s ``pip install -q -e``: nothing on stderr but pip's own index notes, and
    the installed package reads its templates."""
    source = _source_copy(tmp_path)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    python = str(venv / "bin" / "python")
    # as make install does: an older pip does not pass the build backend's warnings on
    subprocess.run([python, "-m", "pip", "install", "-q", "--upgrade", "pip"], check=True)
    install = subprocess.run(
        [python, "-m", "pip", "install", "-q", "--no-deps", "-e", str(source)],
        check=True,
        capture_output=True,
        text=True,
    )
    printed = [ln for ln in (install.stdout + install.stderr).splitlines() if "Location" not in ln]
    assert not [ln for ln in printed if WARNING.search(ln) or "Editable" in ln], printed
    read = subprocess.run(
        [
            python,
            "-c",
            "import importlib.resources as r; "
            "print((r.files('coopws.site_templates') / 'style.css').is_file())",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert read.stdout.strip() == "True", read.stderr


@pytest.mark.parametrize("module", sorted(p.stem for p in (ROOT / "benchmarks").glob("*.py")))
def test_every_benchmark_module_imports(module):
    """`make bench` is not run by the suite; an import it lost (a helper moved between test
    modules) would otherwise surface only there."""
    import importlib

    importlib.import_module(f"benchmarks.{module}")
