"""``shakehead diff GOLDEN TEST`` on two asset libraries (folders with a ``library.json``).

Each asset that both libraries hold is diffed as a single job is (:func:`.compare.diff_folders`, with
its own GOLDEN diff.toml unless ``--config`` names one for all); an asset only in GOLDEN is removed
(a failure: its coverage is gone), one only in TEST is added (a failure until ``--update`` takes it
in), an asset that is an error on either side, or whose sequences cannot be compared, fails with that
one line. The verdicts reach CI as for a single job: the table, JUnit with one ``testsuite`` per asset,
the markdown summary and the annotations naming the changed assets, an index report linking every
asset's own report, and ``--update`` of the failing and added assets only.
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from html import escape
from pathlib import Path
from typing import Any

from ..errors import UsageError
from ..files import ensure_dir, write_text
from ..ranges import format_ranges
from . import ci
from .compare import DiffResult, diff_folders
from .update import select, update

SCHEMA = 1


def is_library(path: Path) -> bool:
    """A library's folder (``render --mesh A B folder/``) rather than a single job's: its library.json."""
    return (Path(path) / "library.json").is_file()


def _assets(path: Path, role: str) -> dict[str, dict[str, Any]]:
    """The assets of a library folder by name (library.json's entries)."""
    try:
        lib = json.loads((Path(path) / "library.json").read_text())
        return {e["name"]: e for e in lib["assets"]}
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise UsageError(f"{role} {path}: library.json is unreadable ({err})") from None


@dataclass(frozen=True)
class LibraryDiff:
    """Per asset its :class:`DiffResult`, or the one line that fails it; the assets added and removed."""

    golden: Path
    test: Path
    results: dict[str, DiffResult] = field(default_factory=dict)
    errors: dict[str, str] = field(default_factory=dict)
    added: tuple[str, ...] = ()
    removed: tuple[str, ...] = ()
    config: Path | None = None

    @property
    def names(self) -> list[str]:
        return sorted({*self.results, *self.errors, *self.added, *self.removed})

    @property
    def failed(self) -> list[str]:
        """The assets that fail: a frame changed, an error, added or removed."""
        return sorted({*(n for n, r in self.results.items() if not r.passed), *self.errors, *self.added,
                       *self.removed})

    def verdict(self, name: str) -> tuple[str, str]:
        """(PASS, FAIL, ADDED, REMOVED or ERROR, the one-line reason) of an asset."""
        if name in self.added:
            return "ADDED", f"only in TEST {self.test}"
        if name in self.removed:
            return "REMOVED", f"only in GOLDEN {self.golden}"
        if name in self.errors:
            return "ERROR", self.errors[name]
        r = self.results[name]
        bad = r.failed_frames
        if not bad:
            return "PASS", f"{len(r.frames)} frames pass"
        worst = min((d for d in r.frames if not d.passed), key=lambda d: -d.severity())
        return "FAIL", f"{len(bad)} of {len(r.frames)} frames fail ({format_ranges(bad)}): {ci.reason(worst)}"

    def table(self) -> str:
        return "\n".join(f"{kind:<8} {n:<24} {line}" for n in self.names for kind, line in [self.verdict(n)])

    def summary(self) -> dict[str, Any]:
        return {"schema": SCHEMA, "library": True, "golden": str(self.golden), "test": str(self.test),
                "passed": not self.failed, "failed_assets": self.failed, "added": list(self.added),
                "removed": list(self.removed),
                "assets": {n: {"verdict": kind, "reason": line,
                               **({"failed_frames": self.results[n].failed_frames,
                                   "frames": len(self.results[n].frames)} if n in self.results else {})}
                           for n in self.names for kind, line in [self.verdict(n)]}}

    def junit(self, report: Path | None = None) -> str:
        """JUnit XML: a testsuite per asset (its frames' testcases, as for one job), and for an asset added,
        removed or in error a testsuite of one failing testcase."""
        root = ET.Element("testsuites", name="shakehead.diff")
        tests = fails = 0
        for n in self.names:
            if n in self.results:
                sub = ET.fromstring(ci.junit(self.results[n], None if report is None else report / n))
                suite = sub.find("testsuite")
                suite.set("name", n)
                for case in suite.iter("testcase"):
                    case.set("classname", n)
            else:
                kind, line = self.verdict(n)
                suite = ET.Element("testsuite", name=n, tests="1", failures="1", errors="0", skipped="0", time="0")
                case = ET.SubElement(suite, "testcase", classname=n, name="asset", time="0")
                ET.SubElement(case, "failure", message=f"{kind.lower()}: {line}", type=kind.lower()).text = line
            root.append(suite)
            tests += int(suite.get("tests", "0"))
            fails += int(suite.get("failures", "0"))
        root.set("tests", str(tests))
        root.set("failures", str(fails))
        root.set("errors", "0")
        ET.indent(root)
        return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"

    def accept_command(self) -> str:
        cmd = ["python", "-m", "shakehead.diff", str(self.golden), str(self.test)]
        if self.config is not None:
            cmd += ["--config", str(self.config)]
        return shlex.join([*cmd, "--update"])

    def summary_markdown(self) -> str:
        failed = self.failed
        lines = [f"## shakehead diff: {'PASS' if not failed else 'FAIL'}", "",
                 f"**{len(self.names) - len(failed)} of {len(self.names)} assets pass**"
                 + (f" (failed: {', '.join(failed)})" if failed else "") + ".", "",
                 f"GOLDEN library `{self.golden}` vs TEST library `{self.test}`.", "",
                 "| asset | verdict | reason |", "|---|---|---|"]
        for n in sorted(self.names, key=lambda n: (n not in failed, n)):
            kind, line = self.verdict(n)
            lines.append(f"| {ci._cell(n)} | {kind if kind == 'PASS' else f'**{kind}**'} | {ci._cell(line)} |")
        if failed:
            lines += ["", "To accept the failing and added assets as the new golden ones:", "", "```sh",
                      self.accept_command(), "```"]
        return ("\n".join(lines) + "\n").replace("data:", "data&#58;")[: ci.MAX_SUMMARY_BYTES // 2]

    def annotations(self) -> list[str]:
        """A ``::error`` per failing asset (at most 10), naming it."""
        out = []
        for n in self.failed[: ci.MAX_ANNOTATIONS]:
            kind, line = self.verdict(n)
            out.append(f"::error title={ci._escape(f'shakehead.diff {n}', prop=True)}::"
                       f"{ci._escape(f'{kind}: {line}')}")
        return out

    def write_report(self, folder: Path) -> Path:
        """Each asset's report in ``folder/<name>/`` and an index page linking them, with summary.json."""
        folder = ensure_dir(folder)
        for n, r in self.results.items():
            r.write_report(folder / n)
        write_text(folder / "summary.json", json.dumps(self.summary(), indent=1) + "\n")
        rows = []
        for n in sorted(self.names, key=lambda n: (n not in self.failed, n)):
            kind, line = self.verdict(n)
            name = (f'<a href="{escape(n, quote=True)}/index.html">{escape(n)}</a>' if n in self.results
                    else escape(n))
            rows.append(f'<tr class="{kind.lower()}"><td>{name}</td><td>{kind}</td><td>{escape(line)}</td></tr>')
        page = (f"<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>shakehead diff: "
                f"{'PASS' if not self.failed else 'FAIL'}</title><style>body{{font:14px system-ui,sans-serif;"
                f"margin:16px}}td,th{{padding:3px 10px;text-align:left}}tr.fail td,tr.error td,tr.added td,"
                f"tr.removed td{{color:#b00}}</style></head><body><h1>shakehead diff: "
                f"{len(self.names) - len(self.failed)} of {len(self.names)} assets pass</h1>"
                f"<p>GOLDEN {escape(str(self.golden))} vs TEST {escape(str(self.test))}</p><table>"
                f"<tr><th>asset</th><th>verdict</th><th>reason</th></tr>{''.join(rows)}</table></body></html>\n")
        write_text(folder / "index.html", page)
        return folder / "index.html"

    def update(self, mode: str, log) -> list[str]:
        """``--update``: the failing assets' golden frames (``all``: every frame of theirs) rewritten from
        TEST, and each added asset's folder taken in whole; returns the assets updated."""
        done = []
        for n, r in sorted(self.results.items()):
            todo = select(list(r.frames), mode, None)
            if todo and (mode == "all" or not r.passed):
                update(r.golden, r.test, todo, log=log, results=list(r.frames))
                done.append(n)
        if self.added:
            entries = _assets(self.golden, "GOLDEN")
            theirs = _assets(self.test, "TEST")
            for n in self.added:  # staged inside GOLDEN (one file system), then one rename
                staging = self.golden / f".update-{os.getpid()}-{n}"
                shutil.rmtree(staging, ignore_errors=True)
                shutil.copytree(self.test / n, staging)
                os.replace(staging, self.golden / n)
                entries[n] = theirs[n]
                done.append(n)
                log(f"shakehead.diff: took in the added asset {n} from TEST")
            lib = json.loads((self.golden / "library.json").read_text())
            lib["assets"] = [entries[k] for k in sorted(entries)]
            write_text(self.golden / "library.json", json.dumps(lib, indent=1) + "\n")
        return done


def diff_libraries(golden: Path, test: Path, only: str | None = None, allow_new: bool = False,
                   config: Path | None = None, only_what: str = "only") -> LibraryDiff:
    """Diff two library folders asset by asset (see the module doc).

    Raises
    ------
    UsageError
        When one side is a library and the other is not, or a library.json cannot be read.
    """
    golden, test = Path(golden), Path(test)
    if is_library(golden) != is_library(test):
        lib, one = (golden, test) if is_library(golden) else (test, golden)
        raise UsageError(f"{lib} is an asset library (library.json) and {one} is not: diff two libraries, "
                         f"or two single jobs (e.g. {lib / 'NAME'} against {one})")
    g, t = _assets(golden, "GOLDEN"), _assets(test, "TEST")
    results: dict[str, DiffResult] = {}
    errors: dict[str, str] = {}
    for n in sorted(set(g) & set(t)):
        bad = [f"{role}: {e['error']}" for role, e in (("GOLDEN", g[n]), ("TEST", t[n])) if e.get("error")]
        if bad:
            errors[n] = "; ".join(bad)
            continue
        try:
            results[n] = diff_folders(golden / n, test / n, only, allow_new=allow_new, config=config,
                                      only_what=only_what)
        except UsageError as err:  # this asset's sequences cannot be compared: it fails, the others go on
            errors[n] = str(err)
    return LibraryDiff(golden, test, results, errors, tuple(sorted(set(t) - set(g))), tuple(sorted(set(g) - set(t))),
                       config)
