"""The documentation: docs/ builds strictly (MkDocs, the API reference from the docstrings), and every
Python example in it and in README.md runs in the tests."""

import os
import re
import shutil
import subprocess
import sys

from conftest import DOCS, ROOT, require_module

#: examples with a test of their own, which also checks what they compute: marker name -> that test's file
TESTED_ELSEWHERE = {"api": "tests/test_api.py", "camera": "tests/render/test_passes.py",
                    "readme": "tests/test_api.py"}
EXAMPLE = re.compile(r"(?:<!-- (\w+) example -->\n)?```python\n(.*?)```", re.S)


def _build(config, site):
    return subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(config),
                           "-d", str(site)], capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))


def test_docs_build_strictly(tmp_path):
    require_module("mkdocs")
    require_module("mkdocstrings_handlers.python")
    r = _build(ROOT / "docs" / "mkdocs.yml", tmp_path / "site")
    assert r.returncode == 0, r.stdout + r.stderr
    api = (tmp_path / "site" / "api" / "index.html").read_text()
    # the reference is generated from the docstrings: a docstring's own words are on the page
    assert "A validated scene from a TOML file" in api and "ShakeheadError" in api


def test_a_broken_link_or_reference_fails_the_build(tmp_path):
    require_module("mkdocs")
    require_module("mkdocstrings_handlers.python")
    for bad in ("[the scene file](scene-files.md)", "[views](looks.md#no-such-section)",
                "::: shakehead.api.no_such_function"):
        shutil.copytree(ROOT / "docs", tmp_path / "docs", dirs_exist_ok=True)
        page = tmp_path / "docs" / "pages" / "motion.md"
        page.write_text((DOCS / "motion.md").read_text() + f"\n\n{bad}\n")
        r = _build(tmp_path / "docs" / "mkdocs.yml", tmp_path / "site")
        assert r.returncode != 0, f"the docs built with {bad!r}"


def _examples():
    for page in [ROOT / "README.md", *sorted(DOCS.glob("*.md"))]:
        for m in EXAMPLE.finditer(page.read_text()):
            yield page, m.group(1), m.group(2)


def test_every_python_example_runs(tmp_path):
    found = list(_examples())
    assert {name for _, name, _ in found if name} >= set(TESTED_ELSEWHERE)
    for page, name, code in found:
        if name in TESTED_ELSEWHERE:  # run by its own test: check that it is
            assert f'docs_example("{name}")' in (ROOT / TESTED_ELSEWHERE[name]).read_text() \
                or f"<!-- {name} example -->" in (ROOT / TESTED_ELSEWHERE[name]).read_text()
            continue
        r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                           timeout=600, env=dict(os.environ, PYTHONPATH=str(ROOT)))
        assert r.returncode == 0, f"{page.name}: example fails:\n{code}\n{r.stderr[-2000:]}"


def test_readme_links_resolve():
    """README.md is the front door: its links into docs/ (read on a forge, not built) name files that exist."""
    links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", (ROOT / "README.md").read_text())
    assert any(link.startswith("docs/") for link in links)
    assert [link for link in links if "://" not in link and not (ROOT / link).exists()] == []


def test_the_design_page_names_every_module():
    """docs/pages/design.md is the map of the package: a module missing from it is a module nobody can find."""
    text = (DOCS / "design.md").read_text()
    pkg = ROOT / "shakehead"
    missing = []
    for path in sorted(pkg.rglob("*.py")):
        rel = path.relative_to(pkg)
        if rel.name == "__init__.py" and rel.parent != rel.parent.parent:
            continue  # a subpackage is named by its folder
        stem = rel.stem
        if stem == "__main__":
            name = f"{rel.parent.as_posix()}/__main__.py" if rel.parent.parts else "__main__.py"
            if name not in text and "__main__" not in text:
                missing.append(name)
        elif not re.search(rf"\b{re.escape(stem)}\b", text):
            missing.append(rel.as_posix())
    assert missing == [], f"modules not on docs/pages/design.md: {missing}"
