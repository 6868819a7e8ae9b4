"""The package installs from the checkout with its data and declares what requirements*.txt install."""

import json
import site
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parents[1]


def _names(lines):
    return {Requirement(line).name.lower() for line in lines}


def _requirements_file(name):
    lines = (ROOT / name).read_text(encoding="utf-8").splitlines()
    return [line.split("#")[0].strip() for line in lines if line.split("#")[0].strip() and not line.startswith("-r")]


def test_requirements_files_match_pyproject():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    extras = project["optional-dependencies"]
    declared = _names(project["dependencies"]) | _names(extras["dashboard"])
    assert _names(_requirements_file("requirements.txt")) == declared, (
        "requirements.txt and pyproject.toml differ: declare each runtime package in [project] dependencies "
        "(core) or the dashboard extra, and list the same packages in requirements.txt")
    dev = _names(r for r in extras["dev"] if not r.startswith("collector-model"))
    assert _names(_requirements_file("requirements-dev.txt")) == dev


def _see_running_site_packages(python):
    """Make the venv at ``python`` see the packages of the interpreter running the tests.

    ``--system-site-packages`` reaches the base interpreter's packages only; when the tests themselves run
    in a virtual environment (as the README's commands usually are), its packages would be missing. A
    ``.pth`` file appends the running interpreter's site directories after the venv's own, where the
    wheel is installed.
    """
    own = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                         check=True, capture_output=True, text=True).stdout.strip()
    running = [*site.getsitepackages(), site.getusersitepackages()]
    Path(own, "running_interpreter.pth").write_text("\n".join(running) + "\n", encoding="utf-8")


@pytest.mark.slow
def test_installed_wheel_validates_like_the_checkout(tmp_path):
    venv = tmp_path / "venv"
    # No network: the venv sees the installed dependencies and build backend, and pip builds without isolation.
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", "--system-site-packages", str(venv)], check=True)
    python = venv / "bin" / "python"
    _see_running_site_packages(python)
    subprocess.run([str(python), "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                    "--disable-pip-version-check", "--no-index", str(ROOT)], check=True, cwd=tmp_path)
    run = lambda *args, cwd: subprocess.run([*args], check=True, cwd=cwd, capture_output=True, text=True).stdout  # noqa: E731
    where = json.loads(run(str(python), "-c", "import json, collector_model.inputs.spec as s, "
                           "collector_model.workbench.study_workbench as w; "
                           "print(json.dumps([str(s.DATA_DIR), sorted(p.name for p in w.EXAMPLE_SCENARIOS_DIR.glob('*.toml'))]))",
                           cwd=tmp_path))
    data_dir = Path(where[0])
    assert data_dir.is_relative_to(venv) and data_dir.parts[-2:] == ("collector_model", "data")
    assert where[1] == sorted(p.name for p in (ROOT / "data" / "scenarios").glob("*.toml"))
    assert {p.name for p in data_dir.glob("*.csv")} == {p.name for p in (ROOT / "data").glob("*.csv")}
    # as with the core dependencies alone: the dashboard extra's packages cannot be imported
    core_only = ("import runpy, sys; sys.modules.update(dict.fromkeys(['plotly', 'kaleido', 'streamlit'])); "
                 "sys.argv = ['collector_model', 'validate', '--json']; runpy.run_module('collector_model', run_name='__main__')")
    installed = json.loads(run(str(python), "-c", core_only, cwd=tmp_path))
    checkout = json.loads(run(sys.executable, "-m", "collector_model", "validate", "--json", cwd=ROOT))
    assert installed == checkout and installed["fuel_rate"]["n"] == 36
    # the migrations ship inside the package: an installed command creates a project database from empty
    db = {"COLLECTOR_DB_URL": f"sqlite:///{tmp_path / 'projects.sqlite'}", "PATH": "/usr/bin:/bin"}
    made = subprocess.run([str(python), "-m", "collector_model", "projects", "create", "installed"], check=True,
                          cwd=tmp_path, capture_output=True, text=True, env=db).stdout.strip()
    assert len(made) == 24 and (tmp_path / "projects.sqlite").is_file()


def test_docker_image_compiles_the_python_it_copies():
    """The image sets PYTHONDONTWRITEBYTECODE, so a container never writes compiled modules: the package and the
    pages' helper modules are compiled at build time, after they are copied (else each command and each server
    start compiles them again)."""
    lines = [line.split() for line in (ROOT / "Dockerfile").read_text(encoding="utf-8").splitlines()]
    assert ["ENV", "PYTHONDONTWRITEBYTECODE=1"] in [w[:2] for w in lines]
    copies = {w[1]: i for i, w in enumerate(lines) if w[:1] == ["COPY"]}
    compiled = [i for i, w in enumerate(lines) if w[:4] == ["RUN", "python", "-m", "compileall"]]
    assert len(compiled) == 1 and compiled[0] > max(copies.values())
    assert {"collector_model", "pages"} <= set(copies) & set(lines[compiled[0]])
