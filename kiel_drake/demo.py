"""``kiel-drake demo``: every behaviour on its default scenario, and a web page of what it did.

Writes ``<out>/index.html`` and one page per behaviour of the registry
(:mod:`kiel_drake.behaviors.registry`) with its measured values beside the report's values
and the targets (all from the registry), its detail tables and figures, and a Meshcat
recording of its episode (``Meshcat.StartRecording`` → ``PublishRecording`` →
``StaticHtml``) that plays offline in a browser. A behaviour that fails is shown as failed
on its page and on the terminal; the others still run and their pages are still written.
Exit code 0 only if every behaviour met its targets.
"""

from __future__ import annotations

import html
import os
import re
import shutil
import subprocess
import tempfile
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from kiel_drake.behaviors.description import Behaviour, Measurement, format_value
from kiel_drake.behaviors.registry import BEHAVIOURS
from kiel_drake.io import write_text

__all__ = ["DemoSection", "run_demo", "run_section", "record_section", "write_site",
           "summary_rows",
           "RecordingCheck", "check_recording", "count_recording_meshes", "chromium"]

#: Chromium's flags for a headless look at a local page (no network traffic, no profile).
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync")

_PROBE = """<script>
setTimeout(function() {
  var n = 0;
  var root = viewer.scene.getObjectByName("drake");
  if (root) { root.traverse(function(o) { if (o.isMesh) { n++; } }); }
  document.title = "kiel-meshes=" + n;
}, 4000);
</script>"""


def chromium() -> str | None:
    """Path of a Chromium on this machine, or ``None``."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


@dataclass(frozen=True)
class RecordingCheck:
    """What headless Chromium saw of a Meshcat recording page (:func:`check_recording`)."""

    #: Meshes under ``/drake`` once loaded (robot, scene); 0 for an empty viewer.
    meshes: int
    #: Whether the page holds the viewer's ``<canvas>``.
    canvas: bool
    #: The page's console lines that report an error (uncaught exceptions among them).
    console_errors: tuple[str, ...]


def check_recording(path: Path, timeout: float = 120.0) -> RecordingCheck | None:
    """Open a Meshcat recording page in headless Chromium once: count the meshes it shows
    under ``/drake`` by the page's own JavaScript, look for its canvas and collect console
    errors. ``None`` without a Chromium, or when Chromium did not finish."""
    browser = chromium()
    if browser is None:
        return None
    text = Path(path).read_text(encoding="utf-8")
    end = text.rfind("</body>")
    if end < 0:
        return RecordingCheck(meshes=0, canvas=False, console_errors=())
    with tempfile.TemporaryDirectory() as folder:
        probe = Path(folder) / "probe.html"
        probe.write_text(text[:end] + _PROBE + text[end:], encoding="utf-8")
        profile = Path(folder) / "profile"
        try:
            proc = subprocess.run([browser, *CHROMIUM_FLAGS, "--virtual-time-budget=10000",
                                   "--enable-logging=stderr", "--v=0",
                                   f"--user-data-dir={profile}", "--dump-dom",
                                   probe.as_uri()], capture_output=True, text=True,
                                  timeout=timeout)
        except (OSError, subprocess.TimeoutExpired):
            return None
    match = re.search(r"kiel-meshes=(\d+)", proc.stdout)
    errors = tuple(line for line in proc.stderr.splitlines()
                   if "CONSOLE" in line and ("Uncaught" in line or "Error" in line))
    return RecordingCheck(meshes=int(match.group(1)) if match else 0,
                          canvas="<canvas" in proc.stdout, console_errors=errors)


def count_recording_meshes(path: Path, timeout: float = 120.0) -> int | None:
    """How many meshes a Meshcat recording page shows under ``/drake`` once loaded (robot,
    scene), counted by the page's own JavaScript in headless Chromium; ``None`` without a
    Chromium. An empty viewer (only the grid) gives 0."""
    check = check_recording(path, timeout)
    return None if check is None else check.meshes


@dataclass(kw_only=True)
class DemoSection:
    """One behaviour's part of the demo."""

    key: str
    title: str
    report: str
    ok: bool = False
    error: str | None = None
    measurements: list[Measurement] = field(default_factory=list)
    tables: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    figures: list[str] = field(default_factory=list)  # paths relative to the site folder
    links: list[tuple[str, str]] = field(default_factory=list)  # (text, relative path)
    recording: str | None = None
    seconds: float = 0.0


# --------------------------------------------------------------------------- site
_STYLE = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}
table{border-collapse:collapse;margin-bottom:1em}td,th{border:1px solid #bbb;padding:4px 8px;
text-align:left}.ok{color:#080}.failed{color:#b00}img{max-width:49%;margin:2px;
border:1px solid #ccc}iframe{width:100%;height:560px;border:1px solid #ccc}"""


#: A table with more columns than this and at most :data:`_FEW_ROWS` rows is shown turned
#: (one row per column, one column per row): a demo's per-trial table of two trials and some
#: twenty fields otherwise ran off the page.
_WIDE_COLUMNS = 8
_FEW_ROWS = 6


def _cell(v: Any) -> str:
    text = format_value(v)
    css = {"yes": ' class="ok"', "NO": ' class="failed"'}.get(text, "")
    return f"<td{css}>{html.escape(text)}</td>"


def _table(rows: Sequence[dict[str, Any]]) -> str:
    if not rows:
        return "<p>(no measurements)</p>"
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    if len(columns) > _WIDE_COLUMNS and len(rows) <= _FEW_ROWS:
        return _turned_table(columns, rows)
    head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)
    body = "".join("<tr>" + "".join(_cell(r.get(c, "")) for c in columns) + "</tr>"
                   for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _turned_table(columns: Sequence[str], rows: Sequence[dict[str, Any]]) -> str:
    """``rows`` with one table row per column: the first column's values head the table
    (one row: every column is a row under "field / value")."""
    if len(rows) == 1:
        head = "<th>field</th><th>value</th>"
        rest = columns
    else:
        first, rest = columns[0], columns[1:]
        head = f"<th>{html.escape(first)}</th>" + "".join(
            f"<th>{html.escape(format_value(r.get(first, '')))}</th>" for r in rows)
    body = "".join(f"<tr><th>{html.escape(c)}</th>" + "".join(_cell(r.get(c, "")) for r in rows)
                   + "</tr>" for c in rest)
    return f"<table><tr>{head}</tr>{body}</table>"


def _page(s: DemoSection) -> str:
    status = "ok" if s.ok else "failed"
    figures = "".join(f'<img src="{html.escape(f)}" alt="{html.escape(f)}">' for f in s.figures)
    error = (f'<h2 class="failed">Failed</h2><pre>{html.escape(s.error)}</pre>'
             if s.error else "")
    tables = "".join(f"<h3>{html.escape(title)}</h3>{_table(rows)}"
                     for title, rows in s.tables.items())
    links = "".join(f'<li><a href="{html.escape(p)}">{html.escape(t)}</a></li>'
                    for t, p in s.links)
    recording = (f'<h2>Meshcat recording</h2><p><a href="{s.recording}">open full page</a> '
                 "(press play in the Animations panel)</p>"
                 f'<iframe src="{s.recording}"></iframe>' if s.recording else "")
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(s.title)}"
            f"</title><style>{_STYLE}</style></head><body><p><a href='index.html'>all "
            f"behaviours</a></p><h1>{html.escape(s.title)}</h1><p>Report: "
            f"{html.escape(s.report)} · status: <span class='{status}'>{status}</span> · "
            f"{s.seconds:.0f} s</p>{error}<h2>Measured</h2>"
            f"{_table([m.row() for m in s.measurements])}{tables}"
            + (f"<h2>More</h2><ul>{links}</ul>" if links else "")
            + f"<h2>Figures</h2>{figures}{recording}</body></html>")


def write_site(out: Path, sections: Sequence[DemoSection]) -> Path:
    """Write index.html and one page per section (atomically); returns the index path."""
    out = Path(out)
    items = []
    for s in sections:
        status = "ok" if s.ok else "failed"
        items.append(f'<tr><td><a href="{s.key}.html">{html.escape(s.title)}</a></td>'
                     f'<td>{html.escape(s.report)}</td><td class="{status}">{status}</td>'
                     f"<td>{s.seconds:.0f} s</td></tr>")
        write_text(out / f"{s.key}.html", _page(s))
    index = ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>kiel_drake demo</title>"
             f"<style>{_STYLE}</style></head><body><h1>kiel_drake demo</h1><p>The behaviours of "
             "Kiel report 9901 on a simulated Stäubli RX90, run by Drake.</p><table><tr><th>"
             "behaviour</th><th>report</th><th>status</th><th>time</th></tr>"
             + "".join(items) + "</table></body></html>")
    return write_text(out / "index.html", index)


# --------------------------------------------------------------------------- running
def run_section(behaviour: Behaviour, out: Path, *, meshcat=None,
                log: Callable[[str], None] = print) -> DemoSection:
    """Run ``behaviour`` on its default scenario into ``out/<key>``; never raises."""
    section = DemoSection(key=behaviour.key, title=behaviour.title, report=behaviour.section)
    folder = Path(out) / behaviour.key
    start = time.perf_counter()
    try:
        scenario = behaviour.load_scenario(None, ())
        outcome = behaviour.run(folder, scenario=scenario, seed=0, meshcat=meshcat,
                                log=lambda m: log(f"    {m}"))
        section.measurements, section.ok = behaviour.judge(outcome.values)
        section.tables = outcome.tables
        section.figures = [os.path.relpath(f, out) for f in outcome.figures]
        if not section.ok:
            missed = [m.metric.label for m in section.measurements if m.ok is False]
            section.error = "missed targets: " + "; ".join(missed)
    except Exception as err:  # a failing behaviour must not stop the others
        section.error = f"{type(err).__name__}: {err}\n\n{traceback.format_exc(limit=8)}"
    section.seconds = time.perf_counter() - start
    return section


def record_section(behaviour: Behaviour, out: Path, *, record: bool = True, meshcat=None,
                   log: Callable[[str], None] = print) -> DemoSection:
    """:func:`run_section` with a Meshcat recording of the episode written to
    ``out/<key>/recording.html`` and checked to show the scene (never raises)."""
    if record and meshcat is None:
        from pydrake.geometry import StartMeshcat

        meshcat = StartMeshcat()
    if meshcat is not None:
        meshcat.Delete()
        meshcat.DeleteRecording()
        # Look at the robot's workspace from the front left, a little above the table.
        meshcat.SetCameraPose(camera_in_world=[1.7, -1.2, 1.1],
                              target_in_world=[0.55, 0.0, 0.25])
        meshcat.StartRecording(frames_per_second=20.0)
    section = run_section(behaviour, out, meshcat=meshcat, log=log)
    if meshcat is not None:
        try:
            meshcat.StopRecording()
            meshcat.PublishRecording()
            page = write_text(Path(out) / behaviour.key / "recording.html", meshcat.StaticHtml())
            section.recording = f"{behaviour.key}/recording.html"
            meshes = count_recording_meshes(page)
            if meshes == 0:
                section.ok = False
                section.error = (section.error or "") + "\nthe Meshcat recording is empty"
            elif meshes is not None:
                log(f"    recording: {meshes} meshes in the scene")
        except Exception as err:
            section.error = (section.error or "") + f"\nrecording failed: {err}"
    return section


def _section_in_process(name: str, out: str, record: bool) -> DemoSection:
    """One section in a worker process (the behaviour looked up by name there)."""
    from kiel_drake.behaviors.registry import get

    behaviour = get(name)

    def log(message: str) -> None:
        print(f"[{name}] {message.strip()}", flush=True)

    return record_section(behaviour, Path(out), record=record, log=log)


def run_demo(out: Path, only: Sequence[str] | None = None, record: bool = True,
             log: Callable[[str], None] = print,
             behaviours: Sequence[Behaviour] = BEHAVIOURS,
             workers: int = 1) -> tuple[list[DemoSection], bool]:
    """Run the behaviours (all, or ``only`` those names), write the site after each one.

    ``workers`` > 1 runs that many behaviours at a time in separate processes (each with its
    own Meshcat), longest first; the pages keep the registry's order.
    """
    out = Path(out)
    chosen = [b for b in behaviours if only is None or b.name in only or b.key in only]
    done: dict[str, DemoSection] = {}

    def finished(section: DemoSection, number: int) -> None:
        status = "ok" if section.ok else "FAILED"
        log(f"[{number}/{len(chosen)}] {section.title}: {status} in {section.seconds:.0f} s"
            + ("" if section.ok else f": {str(section.error).splitlines()[0]}"))
        done[section.key] = section
        write_site(out, [done[b.key] for b in chosen if b.key in done])

    if int(workers) <= 1 or len(chosen) <= 1:
        meshcat = None
        if record:
            from pydrake.geometry import StartMeshcat

            meshcat = StartMeshcat()
        for number, behaviour in enumerate(chosen, start=1):
            log(f"[{number}/{len(chosen)}] {behaviour.title} ...")
            finished(record_section(behaviour, out, record=record, meshcat=meshcat, log=log),
                     number)
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        order = sorted(chosen, key=lambda b: -DEMO_SECONDS.get(b.name, 60.0))
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=int(workers), mp_context=context) as pool:
            futures = {pool.submit(_section_in_process, b.name, str(out), record): b
                       for b in order}
            log(f"running {len(chosen)} behaviours, {int(workers)} at a time ...")
            for number, future in enumerate(as_completed(futures), start=1):
                behaviour = futures[future]
                try:
                    section = future.result()
                except Exception as err:  # the worker process itself died
                    section = DemoSection(key=behaviour.key, title=behaviour.title,
                                          report=behaviour.section,
                                          error=f"{type(err).__name__}: {err}")
                finished(section, number)
    sections = [done[b.key] for b in chosen]
    return sections, all(s.ok for s in sections) and bool(sections)


#: Rough demo times (s) of the behaviours, to start the longest first when running several
#: at a time.
DEMO_SECONDS = {"arrange": 180.0, "spanner": 60.0, "boundary": 45.0, "fridge": 40.0,
                "pick-place": 8.0}


def summary_rows(sections: Sequence[DemoSection]) -> list[dict[str, Any]]:
    """One row per behaviour: title, status, seconds."""
    return [{"behaviour": s.title, "status": "ok" if s.ok else "FAILED",
             "seconds": round(s.seconds, 1)} for s in sections]
