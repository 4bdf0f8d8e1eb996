"""What a user installing the wheel gets: the shipped configs found by name, a LICENSE, every import declared."""

import ast
import importlib.metadata
import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("lerobot_juicer", "lerobot_policy_juicer")
CONFIGS = ("juicer_dp_cpu", "juicer_dp_paper", "juicer_dp_quick")
# Not part of the source a wheel is built from.
UNTRACKED = (
    ".git",
    ".venv",
    "outputs",
    "build",
    "dist",
    "__pycache__",
    "*.egg-info",
    ".*_cache",
    ".gl",
    ".whl",
)


def _requirement_name(requirement: str) -> str:
    return re.split(r"[\s\[<>=!~;]", requirement, maxsplit=1)[0]


def _normalise(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


@pytest.fixture(scope="module")
def installed_wheel(tmp_path_factory) -> Path:
    """The wheel built from a copy of the source, installed (without dependencies) into a fresh target."""
    work = tmp_path_factory.mktemp("wheel")
    source = work / "src"
    shutil.copytree(REPO_ROOT, source, ignore=shutil.ignore_patterns(*UNTRACKED))
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run(
        [*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", str(work / "dist"), str(source)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    [wheel] = (work / "dist").glob("*.whl")
    target = work / "site"
    subprocess.run(
        [*pip, "install", "--no-deps", "--no-index", "--target", str(target), str(wheel)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    return wheel


def test_wheel_holds_the_configs_and_the_license(installed_wheel):
    names = zipfile.ZipFile(installed_wheel).namelist()
    for name in CONFIGS:
        assert f"lerobot_juicer/configs/{name}.json" in names
    [license_file] = [n for n in names if n.endswith("dist-info/licenses/LICENSE")]
    text = zipfile.ZipFile(installed_wheel).read(license_file).decode()
    assert "Apache License" in text and "Version 2.0, January 2004" in text
    assert "END OF TERMS AND CONDITIONS" in text  # the full text, not a notice


@pytest.mark.parametrize("name", CONFIGS)
def test_installed_juicer_config_prints_a_path_inside_the_install(installed_wheel, name, tmp_path):
    """`lerobot-train --config_path=$(juicer-config NAME)` from anywhere: the installed copy, not a checkout."""
    site = installed_wheel.parent.parent / "site"
    env = {**os.environ, "PYTHONPATH": str(site)}
    result = subprocess.run(
        [str(site / "bin" / "juicer-config"), name],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=120,
        check=True,
    )
    path = Path(result.stdout.strip())
    assert path == site / "lerobot_juicer" / "configs" / f"{name}.json"
    assert json.loads(path.read_text())["policy"]["type"] == "juicer_dp"


def test_juicer_config_refuses_an_unknown_name_listing_the_names():
    result = subprocess.run(
        [sys.executable, "-m", "lerobot_juicer.configs", "juicer_dp_huge"],
        capture_output=True,
        text=True,
        cwd=REPO_ROOT,
        timeout=120,
    )
    assert result.returncode == 1
    assert result.stderr.strip() == (
        "juicer-config: no shipped config 'juicer_dp_huge'; choose one of: " + ", ".join(CONFIGS)
    )


def _third_party_imports() -> dict[str, str]:
    """Top-level third-party module -> one file importing it, over every module of the packages."""
    local = {*PACKAGES, *sys.stdlib_module_names}
    found = {}
    for package in PACKAGES:
        for path in sorted((REPO_ROOT / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Import):
                    modules = [alias.name for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    modules = [node.module]
                else:
                    continue
                for module in modules:
                    top = module.split(".")[0]
                    if top not in local:
                        found.setdefault(top, str(path.relative_to(REPO_ROOT)))
    return found


def _lerobot_extra_requirements(extras: set[str]) -> set[str]:
    """Distributions LeRobot's installed metadata brings with `extras` (following lerobot[...] references)."""
    requires = importlib.metadata.requires("lerobot") or []
    names, todo, seen = set(), set(extras), set()
    while todo:
        extra = todo.pop()
        seen.add(extra)
        for requirement in requires:
            marker = re.search(r"extra\s*==\s*['\"]([^'\"]+)['\"]", requirement)
            if not marker or marker.group(1) != extra:
                continue
            name = _requirement_name(requirement)
            if name == "lerobot":
                nested = re.search(r"\[([^\]]+)\]", requirement).group(1)
                todo |= {e.strip() for e in nested.split(",")} - seen
            else:
                names.add(_normalise(name))
    return names


def test_every_third_party_import_is_declared():
    """Declared in pyproject.toml's dependencies, or brought by a LeRobot extra that the requirement names."""
    project = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["project"]
    dependencies = project["dependencies"]
    # Our own optional extras (not the test tools) count: their imports are lazy and say which extra to install.
    optional = [r for name, reqs in project["optional-dependencies"].items() if name != "test" for r in reqs]
    declared = {_normalise(_requirement_name(r)) for r in [*dependencies, *optional]}
    [lerobot] = [r for r in dependencies if _requirement_name(r) == "lerobot"]
    extras = {e.strip() for e in re.search(r"\[([^\]]+)\]", lerobot).group(1).split(",")}
    provided = declared | _lerobot_extra_requirements(extras)
    distributions = importlib.metadata.packages_distributions()
    imports = _third_party_imports()
    assert {"torch", "scipy", "mujoco", "transformers"} <= set(imports)  # the scan sees the real imports
    undeclared = {
        module: path
        for module, path in imports.items()
        if not {_normalise(d) for d in distributions.get(module, [module])} & provided
    }
    assert not undeclared, f"imported but not declared in pyproject.toml: {undeclared}"
