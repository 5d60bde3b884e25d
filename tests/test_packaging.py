"""Packaging (ament_python + pip), Makefile, CI script and README structure.

The colcon build of the package is tested with the node (tests of the node engineer).
"""

from __future__ import annotations

import ast
import configparser
import os
import re
import shutil
import stat
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

import drillstring_sim

REPO = Path(__file__).resolve().parents[1]
PKG = "drillstring_sim"

EXEC_DEPENDS = {
    "rclpy",
    "std_msgs",
    "geometry_msgs",
    "nav_msgs",
    "diagnostic_msgs",
    "rosgraph_msgs",
    "builtin_interfaces",
    "python3-numpy",
    "python3-scipy",
    "python3-yaml",
    "python3-matplotlib",
}


def _clean_env() -> dict[str, str]:
    env = dict(os.environ)
    env.pop("ROS_DISTRO", None)
    return env


def _setup_py(*args: str, env: dict[str, str] | None = None) -> None:
    subprocess.run(
        [sys.executable, "setup.py", "-q", *args],
        cwd=REPO,
        env=env or _clean_env(),
        check=True,
        capture_output=True,
        timeout=120,
    )


# -- package.xml, setup.py, setup.cfg ------------------------------------------------------------


def test_package_xml() -> None:
    root = ET.parse(REPO / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == PKG
    assert root.findtext("version") == drillstring_sim.__version__
    assert root.findtext("license") and root.find("maintainer").get("email")  # type: ignore[union-attr]
    assert (root.findtext("description") or "").strip()
    exec_depends = {e.text for e in root.findall("exec_depend")}
    assert exec_depends >= EXEC_DEPENDS, EXEC_DEPENDS - exec_depends
    assert "python3-pytest" in {e.text for e in root.findall("test_depend")}
    assert root.findtext("buildtool_depend") == "ament_python"
    assert root.findtext("export/build_type") == "ament_python"


def test_ament_resource_marker() -> None:
    marker = REPO / "resource" / PKG
    assert marker.is_file() and marker.stat().st_size == 0


def test_setup_cfg_puts_scripts_in_lib() -> None:
    cfg = configparser.ConfigParser()
    cfg.read(REPO / "setup.cfg")
    assert cfg["develop"]["script_dir"] == f"$base/lib/{PKG}"
    assert cfg["install"]["install_scripts"] == f"$base/lib/{PKG}"


@pytest.fixture(scope="module")
def egg_info(tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("egg")
    _setup_py("egg_info", "--egg-base", str(base))
    return base / f"{PKG}.egg-info"


def test_setup_metadata(egg_info: Path) -> None:
    pkg_info = (egg_info / "PKG-INFO").read_text(encoding="utf-8")
    assert f"Version: {drillstring_sim.__version__}" in pkg_info
    assert "Requires-Python: >=3.11" in pkg_info
    assert (egg_info / "top_level.txt").read_text().split() == [PKG]  # tests not packaged


def test_console_scripts(egg_info: Path) -> None:
    ep = configparser.ConfigParser()
    ep.read(egg_info / "entry_points.txt")
    scripts = {k: v.replace(" ", "") for k, v in ep["console_scripts"].items()}
    assert scripts == {
        "drillstring-sim": f"{PKG}.cli:main",
        "sim_node": f"{PKG}.node.launch:main",
        "softtorque_node": f"{PKG}.node.controllers:softtorque_main",
        "ahc_node": f"{PKG}.node.controllers:ahc_main",
        "autodriller_node": f"{PKG}.node.autodriller_node:main",
        "example_controller": f"{PKG}.node.example_controller:main",
    }
    # Each target module exists and defines main() (parsed, not imported: no rclpy here).
    for target in scripts.values():
        module, func = target.split(":")
        source = REPO / (module.replace(".", "/") + ".py")
        tree = ast.parse(source.read_text(encoding="utf-8"))
        names = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
        assert func in names, f"{source} has no {func}()"


def _requires(egg_info: Path) -> dict[str, list[str]]:
    sections: dict[str, list[str]] = {"": []}
    current = ""
    for line in (egg_info / "requires.txt").read_text(encoding="utf-8").splitlines():
        if line.startswith("["):
            current = line.strip("[]")
            sections[current] = []
        elif line.strip():
            sections[current].append(re.split(r"[<>=!;]", line.strip(), maxsplit=1)[0])
    return sections


def test_install_requires_and_dev_extra(egg_info: Path) -> None:
    req = _requires(egg_info)
    assert set(req[""]) >= {
        "numpy",
        "scipy",
        "numba",
        "pyyaml",
        "mcap",
        "matplotlib",
        "tqdm",
        "ros-jazzy-rclpy[fastrtps]",
        "ros-jazzy-common-interfaces",
    }
    assert set(req["dev"]) >= {
        "pytest",
        "pytest-timeout",
        "ruff",
        "colcon-common-extensions",
        "setuptools",
        "mcap-ros2-support",
        "rosbags",
    }
    assert set(req["sweep"]) >= {"dask[distributed]", "pyarrow", "bokeh"}
    text = (egg_info / "requires.txt").read_text(encoding="utf-8")
    assert "setuptools<80" in text  # colcon needs it


def test_ros_wheels_not_required_in_a_ros_install(tmp_path: Path) -> None:
    env = _clean_env()
    env["ROS_DISTRO"] = "jazzy"
    _setup_py("egg_info", "--egg-base", str(tmp_path), env=env)
    requires = (tmp_path / f"{PKG}.egg-info" / "requires.txt").read_text(encoding="utf-8")
    assert "ros-jazzy" not in requires and "numpy" in requires


@pytest.fixture(scope="module")
def data_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("prefix")
    _setup_py("install_data", "--install-dir", str(root))
    return root


def test_data_files_layout_for_ros2_run(data_root: Path) -> None:
    index = data_root / "share" / "ament_index" / "resource_index" / "packages" / PKG
    assert index.is_file()
    share = data_root / "share" / PKG
    assert (share / "package.xml").read_bytes() == (REPO / "package.xml").read_bytes()
    assert (share / "config" / "default.yaml").is_file()
    shipped = {p.name for p in (share / "config" / "cases").glob("*.yaml")}
    assert shipped == {p.name for p in (REPO / "config" / "cases").glob("*.yaml")}
    assert len(shipped) >= 18
    sweeps = {p.name for p in (share / "config" / "sweeps").glob("*.yaml")}
    assert sweeps == {p.name for p in (REPO / "config" / "sweeps").glob("*.yaml")} and sweeps
    scenarios = {p.name for p in (share / "config" / "scenarios").glob("*.yaml")}
    assert scenarios == {p.name for p in (REPO / "config" / "scenarios").glob("*.yaml")}
    # the Foxglove layout and the RViz config (docs: README "Watching it live")
    assert (share / "config" / "foxglove" / "drillstring_sim.json").is_file()
    assert (share / "config" / "rviz" / "drillstring_sim.rviz").is_file()
    for name in (
        "sim_node",
        "softtorque_node",
        "ahc_node",
        "autodriller_node",
        "example_controller",
    ):
        launcher = data_root / "lib" / PKG / name
        assert launcher.is_file() and launcher.stat().st_mode & stat.S_IXUSR


def _fake_python(path: Path, log: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f'#!/bin/sh\nfor a in "$@"; do echo "$a"; done > {log}\n', encoding="utf-8")
    path.chmod(0o755)


def test_launcher_runs_the_node_with_the_prefix_python(data_root: Path, tmp_path: Path) -> None:
    prefix = tmp_path / "venv"
    (prefix / "lib" / PKG).mkdir(parents=True)
    launcher = prefix / "lib" / PKG / "sim_node"
    shutil.copy2(data_root / "lib" / PKG / "sim_node", launcher)
    log = tmp_path / "args.txt"
    _fake_python(prefix / "bin" / "python3", log)
    subprocess.run([str(launcher), "--ros-args", "-p", "rate:=2.0"], check=True, timeout=30)
    args = log.read_text().splitlines()
    assert args[0] == "-c" and f"from {PKG}.node.launch import main" in args[1]
    assert args[2:] == ["--ros-args", "-p", "rate:=2.0"]


def test_launcher_falls_back_to_python3_on_path(data_root: Path, tmp_path: Path) -> None:
    # A colcon install prefix has no bin/python3: the launcher uses python3 from PATH.
    prefix = tmp_path / "install" / PKG
    (prefix / "lib" / PKG).mkdir(parents=True)
    launcher = prefix / "lib" / PKG / "sim_node"
    shutil.copy2(data_root / "lib" / PKG / "sim_node", launcher)
    log = tmp_path / "args.txt"
    bindir = tmp_path / "bin"
    _fake_python(bindir / "python3", log)
    env = dict(os.environ, PATH=f"{bindir}:/usr/bin:/bin")
    subprocess.run([str(launcher), "x"], check=True, timeout=30, env=env)
    assert log.read_text().splitlines()[-1] == "x"


# -- pyproject.toml ------------------------------------------------------------------------------


def test_pyproject_tool_sections() -> None:
    data = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    assert set(data) == {"tool"}  # build metadata lives in setup.py (ament_python)
    pytest_cfg = data["tool"]["pytest"]["ini_options"]
    assert pytest_cfg["testpaths"] == ["tests"]
    assert "not slow" in pytest_cfg["addopts"]
    assert any(m.startswith("slow:") for m in pytest_cfg["markers"])
    assert 0 < int(pytest_cfg["timeout"]) <= 600
    assert data["tool"]["ruff"]["line-length"] == 100


# -- Makefile ------------------------------------------------------------------------------------

needs_make = pytest.mark.skipif(shutil.which("make") is None, reason="GNU make not installed")


@pytest.fixture
def make_dir(tmp_path: Path) -> Path:
    for name in ("Makefile", "setup.py", "setup.cfg", "package.xml"):
        shutil.copy2(REPO / name, tmp_path / name)
    return tmp_path


# Variables of an enclosing make (`make test` runs these tests) must not leak into the copies.
_MAKE_VARS = ("MAKEFLAGS", "MAKELEVEL", "MFLAGS", "PYTHON", "PYTEST_ARGS", "ARGS", "CONFIG")


def _make_env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k not in _MAKE_VARS}


def _make_n(cwd: Path, *targets: str) -> str:
    out = subprocess.run(
        ["make", "--no-print-directory", "-n", *targets],
        cwd=cwd,
        env=_make_env(),
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    return out.stdout


@needs_make
def test_make_test_creates_venv_installs_and_runs_pytest(make_dir: Path) -> None:
    out = _make_n(make_dir, "test")
    assert "-m venv .venv" in out
    assert "sys.version_info >= (3, 11)" in out
    assert ".venv/bin/python -m pip install -e '.[dev,sweep,view,gym]'" in out
    assert out.strip().splitlines()[-1].startswith(".venv/bin/python -m pytest")
    assert "-m slow" not in out  # the default suite: pyproject's addopts deselect slow tests
    assert "-m slow" in _make_n(make_dir, "test-slow")


@needs_make
def test_make_reinstalls_only_when_setup_py_changes(make_dir: Path) -> None:
    venv_py = make_dir / ".venv" / "bin" / "python"
    venv_py.parent.mkdir(parents=True)
    venv_py.touch()
    stamp = make_dir / ".venv" / ".drillstring_sim-installed"
    stamp.touch()
    old = stamp.stat().st_mtime - 100
    for name in ("setup.py", "setup.cfg", "package.xml"):
        os.utime(make_dir / name, (old, old))
    out = _make_n(make_dir, "test")
    assert "pip install" not in out and "-m venv" not in out and "-m pytest" in out
    os.utime(make_dir / "setup.py")  # newer than the stamp
    assert "pip install -e '.[dev,sweep,view,gym]'" in _make_n(make_dir, "test")


@needs_make
def test_make_targets_run_the_documented_commands(make_dir: Path) -> None:
    run = _make_n(make_dir, "run")
    assert "bags/" in run and "Ctrl-C" in run
    # the node with its dashboard (127.0.0.1), the node's arguments passed through
    assert run.strip().splitlines()[-1].strip() == (
        '.venv/bin/drillstring-sim dashboard --with-node --port 5006 --node-args ""'
    )
    expected = {
        "offline": ".venv/bin/drillstring-sim run config/default.yaml --out runs/default",
        "bench": ".venv/bin/drillstring-sim bench --element-length 10 --dt 0.001",
        "validate": ".venv/bin/drillstring-sim validate",
        "lint": ".venv/bin/ruff format --check .",
        "format": ".venv/bin/ruff format .",
        "docs": "drillstring_sim.config --markdown > docs/config.md",
    }
    for target, command in expected.items():
        assert command in _make_n(make_dir, target), target
    assert ".venv/bin/ruff check ." in _make_n(make_dir, "lint")
    clean = _make_n(make_dir, "clean")
    assert "build install log" in clean and "__pycache__" in clean
    assert "bags" not in clean and "runs" not in clean and ".venv" not in clean.split("-path")[0]


@needs_make
def test_make_refuses_python_older_than_3_11(make_dir: Path, tmp_path: Path) -> None:
    old = tmp_path / "oldpython"
    old.write_text('#!/bin/sh\ncase "$2" in *platform*) echo 3.10.4;; *) exit 1;; esac\n')
    old.chmod(0o755)
    out = subprocess.run(
        ["make", "--no-print-directory", f"PYTHON={old}", "venv"],
        cwd=make_dir,
        env=_make_env(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode != 0
    assert "3.10.4" in out.stderr and ">= 3.11" in out.stderr
    assert not (make_dir / ".venv").exists()


# -- CI, README, .gitignore ----------------------------------------------------------------------


def test_ci_script() -> None:
    script = REPO / ".ci" / "run"
    assert script.stat().st_mode & stat.S_IXUSR
    text = script.read_text(encoding="utf-8")
    assert text.startswith("#!/usr/bin/env bash\n")
    assert "set -euo pipefail" in text and "make test" in text
    subprocess.run(["bash", "-n", str(script)], check=True, timeout=30)
    assert list((REPO / "tests").glob("test_*.py")), "CI would collect no test (pytest exit 5)"


def test_readme_structure() -> None:
    text = (REPO / "README.md").read_text(encoding="utf-8")
    first_block = re.search(r"```\w*\n(.*?)```", text, re.S)
    assert first_block and first_block.group(1).split("\n") == ["make run", "make test", ""]
    assert text.index("```") < text.index("\n## ")  # the commands come first
    for section in ("## Install", "## Configuration", "## ROS 2 interface", "## Package layout"):
        assert f"\n{section}" in text, section
    for command in (
        "run",
        "bench",
        "bag repair",
        "bag info",
        "replay",
        "resim",
        "analyze",
        "validate",
    ):
        assert f"| `{command}" in text, command
    assert "docs/config.md" in text and "docs/architecture.md" in text
    assert "colcon build" in text and "ros2 run drillstring_sim sim_node" in text


def test_gitignore() -> None:
    lines = set((REPO / ".gitignore").read_text(encoding="utf-8").split())
    assert {".venv/", "build/", "install/", "log/", "runs/", "bags/", "__pycache__/"} <= lines
