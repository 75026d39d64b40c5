"""The project's metadata and its one command: what pip installs and what ``shakehead`` runs."""

import re
import tomllib

import setuptools

from conftest import ROOT, run_module

PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_requires_python_allows_no_interpreter_without_tomllib():
    """scene/parse.py imports tomllib, which Python has from 3.11 on."""
    assert any(re.search(r"^import tomllib$", p.read_text(), re.M) for p in (ROOT / "shakehead").rglob("*.py"))
    spec = PYPROJECT["project"]["requires-python"]
    m = re.fullmatch(r">=\s*(\d+)\.(\d+)", spec.strip())
    assert m, f"requires-python {spec!r}: expected a plain lower bound like >=3.11"
    assert (int(m.group(1)), int(m.group(2))) >= (3, 11), spec


def test_every_subpackage_is_packaged():
    """A wheel must hold shakehead.scene, shakehead.motion, ... and not only the top package."""
    tool = PYPROJECT["tool"]["setuptools"]
    wanted = {".".join(p.relative_to(ROOT).parent.parts) for p in (ROOT / "shakehead").rglob("__init__.py")}
    if "packages" in tool and isinstance(tool["packages"], list):
        packaged = set(tool["packages"])
    else:
        find = tool["packages"]["find"]
        packaged = set(setuptools.find_packages(str(ROOT), include=find.get("include", ["*"]),
                                                exclude=find.get("exclude", ())))
    assert wanted <= packaged, sorted(wanted - packaged)


def test_console_script_is_the_module_entry_point():
    assert PYPROJECT["project"]["scripts"]["shakehead"] == "shakehead.__main__:main"


def test_python_m_shakehead_lists_the_commands():
    r = run_module("shakehead")
    assert r.returncode == 0, r.stderr
    listed = re.findall(r"^  (\w+)  ", r.stdout, re.M)
    assert listed == ["render", "spline", "diff", "review", "bench", "headmesh"], r.stdout


def test_version_from_both_entry_points():
    import shakehead
    from shakehead.__main__ import main

    r = run_module("shakehead", "--version")
    assert r.returncode == 0 and r.stdout == f"shakehead {shakehead.__version__}\n", r.stdout + r.stderr
    assert main(["-V"]) == 0


def test_subcommand_is_the_module_command():
    via = run_module("shakehead", "spline", "--frames", "3", "--stdout")
    direct = run_module("shakehead.spline", "--frames", "3", "--stdout")
    assert via.returncode == direct.returncode == 0, via.stderr + direct.stderr
    assert via.stdout == direct.stdout and '"frames_per_key": 3' in via.stdout


def test_unknown_subcommand_is_one_line_and_exit_2():
    r = run_module("shakehead", "rendr")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "unknown command 'rendr'" in lines[0] and "did you mean 'render'" in lines[0], r.stderr
    assert "Traceback" not in r.stderr and not r.stdout


def _declared() -> list:
    from packaging.requirements import Requirement

    extras = PYPROJECT["project"]["optional-dependencies"]
    return [Requirement(r) for r in PYPROJECT["project"]["dependencies"] + extras["test"]]


def test_declared_ranges_hold_the_installed_versions():
    """The suite runs on what is installed: a range that excludes it states versions nobody tested."""
    from importlib.metadata import PackageNotFoundError, version

    outside = []
    for req in _declared():
        try:
            have = version(req.name)
        except PackageNotFoundError:
            outside.append(f"{req}: not installed")
            continue
        if not req.specifier.contains(have, prereleases=True):
            outside.append(f"{req}: installed {have}")
    assert not outside, outside


def test_runtime_dependencies_have_upper_bounds():
    """Mitsuba, Dr.Jit and trimesh have broken their APIs between releases: every runtime range is closed."""
    open_ended = [str(r) for r in _declared()[:len(PYPROJECT["project"]["dependencies"])]
                  if not any(s.operator in ("<", "<=", "==", "~=") for s in r.specifier)]
    assert not open_ended, open_ended
