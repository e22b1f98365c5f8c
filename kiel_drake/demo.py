"""``kiel-drake demo``: every behaviour on its default scene, and a web page of what it did.

Writes ``<out>/index.html`` and one page per behaviour with its figures, a table of measured
value / the report's value / target, and a Meshcat recording of the episode
(``Meshcat.StartRecording`` → ``PublishRecording`` → ``StaticHtml``) that plays offline in a
browser. A behaviour that fails is shown as failed on its page and on the terminal; the
others still run and their pages are still written. Exit code 0 only if every behaviour
succeeded.
"""

from __future__ import annotations

import html
import inspect
import os
import tempfile
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["DemoSection", "run_demo", "write_site", "SECTIONS"]


@dataclass
class DemoSection:
    """One behaviour's part of the demo."""

    key: str
    title: str
    report: str
    ok: bool = False
    error: str | None = None
    rows: list[dict] = field(default_factory=list)
    figures: list[str] = field(default_factory=list)  # paths relative to the site folder
    recording: str | None = None
    seconds: float = 0.0


def _write_text(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    with os.fdopen(fd, "w", encoding="utf-8") as handle:
        handle.write(text)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


# --------------------------------------------------------------------------- behaviours
def _demo_pick_place(out: Path, meshcat) -> tuple[list[dict], list[str], bool]:
    from kiel_drake.behaviors.pick_place import run_pick_place
    from kiel_drake.cli import write_png

    result = run_pick_place(seed=0, meshcat=meshcat)
    write_png(out / "pick_place_final.png", result.final_image)
    rows = [
        {"metric": "final block position error",
         "measured": f"{result.position_error_mm:.2f} mm",
         "report": "-", "target": "<= 2 mm"},
        {"metric": "final block rotation error",
         "measured": f"{result.rotation_error_deg:.2f} deg",
         "report": "-", "target": "<= 1 deg"},
        {"metric": "real-time factor (512x512 camera, 10 Hz)",
         "measured": f"{result.realtime_factor:.2f}", "report": "-", "target": ">= 1.0"},
    ]
    ok = result.lifted and result.position_error_mm <= 2 and result.rotation_error_deg <= 1
    return rows, ["pick_place_final.png"], ok


def _demo_arrange(out: Path, meshcat) -> tuple[list[dict], list[str], bool]:
    import cv2

    from kiel_drake.behaviors import arrange
    from kiel_drake.cli import write_png

    setup = arrange.prepare(out / "knowledge", log=lambda m: print(f"    {m}", flush=True),
                            demonstrate_always=True)
    demo = setup.demonstration
    write_png(out / "demo_before.png", arrange.draw_scene(
        demo.before, arrange.recognise_image(demo.before, setup.library), demo.hull))
    write_png(out / "demo_difference.png", cv2.absdiff(*demo.closing_images[:2]))
    write_png(out / "demo_after.png", arrange.draw_scene(demo.after, demo.recognitions_after))
    objects = arrange.random_scene(0, demo.truth_relative)
    result = arrange.apply_relation(setup.library, setup.calibration, setup.relations, objects,
                                    demo.truth_relative, seed=0, meshcat=meshcat)
    recognitions = result.arrangement.recognitions if result.arrangement else []
    write_png(out / "application_before.png", arrange.draw_scene(result.before, recognitions))
    write_png(out / "application_after.png", arrange.draw_scene(
        result.after, arrange.recognise_image(result.after, setup.library)))
    # the relation with a z offset: the nut put on top of the half circle
    top = setup.demonstrations["on_top"]
    write_png(out / "demo_on_top_after.png",
              arrange.draw_scene(top.after, top.recognitions_after))
    objects = arrange.random_scene(0, top.truth_relative, task="on_top")
    on_top = arrange.apply_relation(setup.library, setup.calibration, setup.relations, objects,
                                    top.truth_relative, seed=0, task="on_top",
                                    truth_z=top.truth_z)
    write_png(out / "application_on_top_after.png", arrange.draw_scene(
        on_top.after, arrange.recognise_stacked_image(on_top.after, setup.library)))
    cal = setup.calibration
    rows = [
        {"metric": "calibration residual (9 robot placements)",
         "measured": f"{cal.rms_error_m * 1000:.2f} mm rms ({cal.reprojection_error_px:.2f} px)",
         "report": "not given", "target": "-"},
        {"metric": "height model (block stacked on 4 risers): residual",
         "measured": f"{cal.height_rms_error_m * 1000:.2f} mm rms", "report": "-",
         "target": "-"},
        {"metric": "relation restored: position",
         "measured": f"{result.position_error_mm:.2f} mm",
         "report": "'high precision' (Fig. 5)", "target": "<= 2 mm mean, <= 4 mm max"},
        {"metric": "relation restored: rotation",
         "measured": f"{result.rotation_error_deg:.2f} deg",
         "report": "'high precision' (Fig. 5)", "target": "<= 1 deg mean"},
        {"metric": "grasp checked: the gripper hull (§1.5), or the fingers when the arm hid it",
         "measured": f"{result.grasp_ok} (checked by {result.grasp_checked_by})",
         "report": "yes (Fig. 3)", "target": "yes"},
        {"metric": "what the planner said", "measured": result.message, "report": "-",
         "target": "-"},
        {"metric": "on top (z offset): relation restored, position / rotation / height",
         "measured": f"{on_top.position_error_mm:.2f} mm / {on_top.rotation_error_deg:.2f} deg"
                     f" / {on_top.height_error_mm:.2f} mm",
         "report": "z 'allows that two objects are rearranged upon each other' (§1.6)",
         "target": "<= 2 mm mean, <= 1 deg mean"},
    ]
    figures = ["demo_before.png", "demo_difference.png", "demo_after.png",
               "application_before.png", "application_after.png", "demo_on_top_after.png",
               "application_on_top_after.png"]
    return rows, figures, result.ok and on_top.ok


def _helper_behaviour(module: str) -> Callable:
    """Adapter for behaviour modules exposing ``cli_run(out, seed, log) -> (rows, ok)``."""

    def run(out: Path, meshcat) -> tuple[list[dict], list[str], bool]:
        import importlib

        mod = importlib.import_module(f"kiel_drake.behaviors.{module}")
        kwargs = {"log": lambda m: print(f"    {m}", flush=True)}
        if "meshcat" in inspect.signature(mod.cli_run).parameters:
            kwargs["meshcat"] = meshcat
        rows, ok = mod.cli_run(out, 0, **kwargs)
        figures = sorted(str(p.relative_to(out)) for p in out.rglob("*.png"))
        return rows, figures, ok

    return run


SECTIONS: list[tuple[str, str, str, Callable]] = [
    ("pick_place", "Station and first closed loop: pick and place", "§1.3", _demo_pick_place),
    ("arrange", "1. Arranging objects by demonstration", "chapter 1", _demo_arrange),
]
for _key, _title, _report, _module in (
    ("boundary", "2. Moving along object boundaries (snake)", "chapter 2", "boundary"),
    ("spanner", "3. Learning gripper trajectories (screw spanner)", "chapter 3", "spanner"),
    ("fridge", "4. Navigating with RBF networks (refrigerator)", "chapter 4", "fridge"),
):
    if (Path(__file__).parent / "behaviors" / f"{_module}.py").is_file():
        SECTIONS.append((_key, _title, _report, _helper_behaviour(_module)))


# --------------------------------------------------------------------------- site
_STYLE = """body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}
table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:4px 8px;text-align:left}
.ok{color:#080}.failed{color:#b00}img{max-width:49%;margin:2px;border:1px solid #ccc}
iframe{width:100%;height:520px;border:1px solid #ccc}"""


def _table(rows: list[dict]) -> str:
    if not rows:
        return "<p>(no measurements)</p>"
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)

    def cell(v) -> str:
        if isinstance(v, float):
            v = f"{v:.3f}"
        return f"<td>{html.escape(str(v))}</td>"

    body = "".join("<tr>" + "".join(cell(r.get(c, "")) for c in columns) + "</tr>"
                   for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def write_site(out: Path, sections: list[DemoSection]) -> Path:
    """Write index.html and one page per section (atomically); returns the index path."""
    items = []
    for s in sections:
        status = "ok" if s.ok else "failed"
        items.append(f'<tr><td><a href="{s.key}.html">{html.escape(s.title)}</a></td>'
                     f'<td>{html.escape(s.report)}</td><td class="{status}">{status}</td>'
                     f"<td>{s.seconds:.0f} s</td></tr>")
        figures = "".join(f'<img src="{html.escape(f)}" alt="{html.escape(f)}">'
                          for f in s.figures)
        error = (f'<h2 class="failed">Failed</h2><pre>{html.escape(s.error)}</pre>'
                 if s.error else "")
        recording = (f'<h2>Meshcat recording</h2><p><a href="{s.recording}">open full page</a>'
                     f'</p><iframe src="{s.recording}"></iframe>' if s.recording else "")
        page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(s.title)}"
                f"</title><style>{_STYLE}</style></head><body><p><a href='index.html'>all "
                f"behaviours</a></p><h1>{html.escape(s.title)}</h1><p>Report: "
                f"{html.escape(s.report)} · status: <span class='{status}'>{status}</span></p>"
                f"{error}<h2>Measured</h2>{_table(s.rows)}<h2>Figures</h2>{figures}{recording}"
                "</body></html>")
        _write_text(out / f"{s.key}.html", page)
    index = ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>kiel_drake demo</title>"
             f"<style>{_STYLE}</style></head><body><h1>kiel_drake demo</h1><p>The behaviours of "
             "Kiel report 9901 on a simulated Stäubli RX90, run by Drake.</p><table><tr><th>"
             "behaviour</th><th>report</th><th>status</th><th>time</th></tr>"
             + "".join(items) + "</table></body></html>")
    _write_text(out / "index.html", index)
    return out / "index.html"


def run_demo(out: Path, only: list[str] | None = None, record: bool = True,
             log=print) -> tuple[list[DemoSection], bool]:
    """Run the behaviours (all, or ``only`` those keys), write the site, return the sections."""
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        raise ValueError(f"--out {out} is not writable: {err.strerror or err}") from None
    meshcat = None
    if record:
        from pydrake.geometry import StartMeshcat

        meshcat = StartMeshcat()
    sections: list[DemoSection] = []
    chosen = [s for s in SECTIONS if only is None or s[0] in only]
    for number, (key, title, report, runner) in enumerate(chosen, start=1):
        section = DemoSection(key, title, report)
        log(f"[{number}/{len(chosen)}] {title} ...")
        start = time.perf_counter()
        folder = out / key
        try:
            if meshcat is not None:
                meshcat.Delete()
                meshcat.DeleteRecording()
                meshcat.StartRecording(frames_per_second=20.0)
            rows, figures, ok = runner(folder, meshcat)
            section.rows, section.ok = rows, bool(ok)
            section.figures = [f"{key}/{f}" for f in figures]
            if not ok:
                section.error = "the behaviour ran but missed its targets (see the table)"
        except Exception as err:  # a failing behaviour must not stop the others
            section.error = f"{type(err).__name__}: {err}\n\n{traceback.format_exc(limit=6)}"
        finally:
            if meshcat is not None:
                try:
                    meshcat.StopRecording()
                    meshcat.PublishRecording()
                    _write_text(out / key / "recording.html", meshcat.StaticHtml())
                    section.recording = f"{key}/recording.html"
                except Exception as err:
                    section.error = (section.error or "") + f"\nrecording failed: {err}"
        section.seconds = time.perf_counter() - start
        status = "ok" if section.ok else "FAILED"
        log(f"    {status} in {section.seconds:.0f} s"
            + ("" if section.ok else f": {str(section.error).splitlines()[0]}"))
        sections.append(section)
        write_site(out, sections)
    return sections, all(s.ok for s in sections) and bool(sections)


def summary_rows(sections: list[DemoSection]) -> list[dict]:
    return [{"behaviour": s.title, "status": "ok" if s.ok else "FAILED",
             "seconds": float(np.round(s.seconds, 1))} for s in sections]
