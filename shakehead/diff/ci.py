"""The diff's verdict where CI shows it: JUnit XML, a GitHub job summary, ``::error`` annotations.

- JUnit (GitLab, Jenkins, GitHub test reporters): one ``testsuite`` per
  diffed sequence, one ``testcase`` per frame (``classname`` the sequence,
  ``name`` the frame, ``time`` the seconds the frame's diff took), a
  ``failure`` with the one-line reason, and ``[[ATTACHMENT|path]]`` in
  ``system-out`` naming the frame's image in the report folder.
- The summary: GitHub-flavoured markdown (verdict, counts, the worst frames
  with reasons and figures, the command that accepts them), under 1 MiB and
  without data: URIs (GitHub strips them).
- Annotations: at most 10 ``::error`` lines (GitHub's limit a step), worst first.
"""

from __future__ import annotations

import shlex
import xml.etree.ElementTree as ET
from pathlib import Path

from ..files import atomic_path, ensure_dir
from ..output.frames import to_srgb8, write_png
from ..ranges import format_ranges

MAX_ANNOTATIONS = 10
MAX_SUMMARY_BYTES = 1 << 20
SUMMARY_ROWS = 20


def sequence_name(result) -> str:
    """The name of the diffed sequence: the TEST scene's name, else its folder's."""
    settings = (result.test.report or {}).get("settings") or {}
    return str(settings.get("name") or result.test.path.resolve().name)


def frame_name(index: int) -> str:
    return f"frame {index:04d}"


def reason(d) -> str:
    """The one-line reason a frame failed ('' when it passed)."""
    return "; ".join(d.failures).replace("\n", " ")


def frame_image(report: Path, index: int) -> Path:
    """Where :meth:`DiffResult.write_report` puts a frame's golden | test | difference image."""
    return report / "frames" / f"{index:04d}.png"


def junit(result, report: Path | None = None) -> str:
    """The JUnit XML of a diff (``report``: the report folder, whose frame images are attached)."""
    seq = sequence_name(result)
    frames = sorted(result.frames, key=lambda d: d.index)
    fails = sum(not d.passed for d in frames)
    total = sum(d.seconds for d in frames)
    root = ET.Element("testsuites", name="shakehead.diff", tests=str(len(frames)), failures=str(fails),
                      errors="0", time=f"{total:.3f}")
    suite = ET.SubElement(root, "testsuite", name=seq, tests=str(len(frames)), failures=str(fails), errors="0",
                          skipped="0", time=f"{total:.3f}")
    props = ET.SubElement(suite, "properties")
    for k, v in (("golden", result.golden.path), ("test", result.test.path)):
        ET.SubElement(props, "property", name=k, value=str(v))
    for d in frames:
        case = ET.SubElement(suite, "testcase", classname=seq, name=frame_name(d.index), time=f"{d.seconds:.3f}")
        if d.index in result.test.frames:  # GitLab shows the file
            case.set("file", result.test.frames[d.index].as_posix())
        if not d.passed:
            line = reason(d)
            f = ET.SubElement(case, "failure", message=line, type=d.mode)
            f.text = "\n".join(d.failures)
        if report is not None:
            ET.SubElement(case, "system-out").text = f"[[ATTACHMENT|{frame_image(report, d.index).as_posix()}]]"
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def accept_command(golden: str | Path, test: str | Path, frames: list[int], config: str | Path | None = None) -> str:
    """The exact command that rewrites ``frames`` of GOLDEN from TEST, under the rules of ``config`` (the
    diff.toml that applied): the summary's, the annotations' and the report's one command."""
    cmd = ["python", "-m", "shakehead.diff", str(golden), str(test)]
    if config is not None:
        cmd += ["--config", str(config)]
    cmd += ["--update", "--only", format_ranges(sorted(frames))]
    return shlex.join(cmd)


def _cell(text: str, limit: int = 300) -> str:
    text = text if len(text) <= limit else text[: limit - 1] + "…"
    return text.replace("|", "\\|").replace("\n", " ")


def summary_markdown(result, config: Path | None = None) -> str:
    """The GitHub-flavoured markdown summary of a diff (see the module docstring); ``config``: its diff.toml."""
    frames = sorted(result.frames, key=lambda d: -d.severity())
    failed = [d for d in frames if not d.passed]
    new = [d for d in failed if d.mode == "new"]
    verdict = "PASS" if not failed else "FAIL"
    ranges = format_ranges(sorted(d.index for d in failed))
    counts = f", {len(failed) - len(new)} changed, {len(new)} new (failed: {ranges})"
    lines = [f"## shakehead diff: {verdict}", "",
             f"**{len(frames) - len(failed)} of {len(frames)} frames pass**"
             + (counts if failed else "") + ".", "",
             f"GOLDEN `{_cell(str(result.golden.path))}` vs TEST `{_cell(str(result.test.path))}`"
             + (f", rules from `{_cell(str(config))}`" if config else "") + ".", ""]
    shown = frames[:SUMMARY_ROWS]
    lines += ["| frame | verdict | rule | px fail | block z | mean z | flicker z | FLIP | PSNR | reason |",
              "|---:|---|---|---:|---:|---:|---:|---:|---:|---|"]
    for d in shown:
        lines.append(f"| {d.index} | {'pass' if d.passed else '**FAIL**'} | {_cell(d.rule)} | "
                     f"{100 * d.fail_fraction:.2f}% | {d.max_block_z:.1f} | {d.global_z:+.1f} | {d.temporal_z:+.1f} | "
                     f"{d.flip_mean:.4f} | {d.compare.get('psnr', 0):.1f} | {_cell(reason(d)) or '—'} |")
    if len(frames) > len(shown):
        lines.append(f"\n{len(frames) - len(shown)} more frames not shown (all in the JSON and the report).")
    if failed:
        lines += ["", "To accept the failing frames as the new golden frames:", "", "```sh",
                  accept_command(result.golden.path, result.test.path, [d.index for d in failed], config), "```"]
    text = "\n".join(lines) + "\n"
    return text.replace("data:", "data&#58;")[: MAX_SUMMARY_BYTES // 2]  # characters: at most 2 bytes each here


def _escape(text: str, prop: bool = False) -> str:
    """A workflow command's message (or, with ``prop``, property value) escaped as GitHub's toolkit does."""
    text = text.replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")
    return text.replace(":", "%3A").replace(",", "%2C") if prop else text


def annotations(result) -> list[str]:
    """GitHub ``::error`` workflow commands: one per failing frame, worst first, at most 10."""
    seq = sequence_name(result)
    worst = [d for d in sorted(result.frames, key=lambda d: -d.severity()) if not d.passed][:MAX_ANNOTATIONS]
    return [f"::error title={_escape(f'shakehead.diff {seq} {frame_name(d.index)}', prop=True)}::"
            f"{_escape(reason(d))}" for d in worst]


def write_frame_images(report: Path, results) -> None:
    """Per frame, golden | test | |difference| x16 side by side as a PNG (the JUnit attachments)."""
    import numpy as np

    ensure_dir(report / "frames")
    for d in results:
        if "golden" not in d.images:
            continue
        g, t = d.images["golden"], d.images["test"]
        gap = np.full((g.shape[0], 2, 3), 255, np.uint8)
        strip = np.concatenate([to_srgb8(g), gap, to_srgb8(t), gap, to_srgb8(np.abs(t - g) * 16)], axis=1)
        with atomic_path(frame_image(report, d.index)) as tmp:
            write_png(tmp, np.ascontiguousarray(strip))
