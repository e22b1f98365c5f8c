"""``kiel-drake bench sim``: real-time factor of every behaviour's closed loop, and where the
wall time goes.

One row per behaviour: one trial of its evaluation (the registry's
``Evaluation.make_runner(...).run_trial(seed)``: the behaviour's own closed-loop Diagram,
built once, run by Drake's ``Simulator`` on a random scene of its evaluation) — pick-place
(overhead 512²), arrange (the relation's objects and the distractors), boundary (snake, then
following), spanner (two 512² cameras), fridge (the eye-in-hand camera).

Learned knowledge the loops need (model library, calibrations, relations, trajectory
structure, HME and IK mixture) is learned once into ``knowledge`` and reused; its time is
not in the rows.

Each loop runs its trial twice from a reset Context (the same seed: the same simulation).
The first run is timed without a profiler:

* ``wall_s``: time inside the trial (``rtf``, the real-time factor, is simulated seconds
  over this); ``cpu_rtf`` is simulated seconds over the process's CPU time for the trial
  (the renderer's threads count too), a figure that other programs on a shared machine
  disturb less.

The second runs under :mod:`cProfile`, which slows Python calls (the refrigerator's
SUSAN-and-flow detector ran 2.3 times slower profiled), so its time is split into shares
(per cent of the profiled time in ``Simulator.AdvanceTo``/``Initialize``):

* ``render_%``: the RGBA camera images evaluated by the cameras' GreyCamera (the VTK
  render happens in that evaluation); ``frames`` counts them. The station renders only
  when a system evaluates an image (:func:`kiel_drake.robot.station.build_station` has no
  LCM image publisher); a render requested from C++ alone would be counted in physics;
* ``vision_%``: the image processing called from the LeafSystems (:mod:`kiel_drake.vision`,
  :mod:`kiel_drake.learning`, OpenCV calls made by :mod:`kiel_drake.systems`), renders
  excluded;
* ``python_%``: the rest of the Python LeafSystem callbacks (controllers, planners,
  sequencers, the gravity compensation, measuring monitors);
* ``physics_%``: the rest: MultibodyPlant with SAP and hydroelastic contact, SceneGraph
  (it also moves every render actor at every step) and Drake's C++ systems and event
  dispatch.

Profiling inflates the Python shares; the physics share is a lower bound.

The second table lists the Python callbacks that took the most time (class and method
found from the profile's file and line). Hand-written here: grouping a cProfile by the
enclosing class of each function, which :mod:`pstats` does not do.
"""

from __future__ import annotations

import argparse
import ast
import cProfile
import functools
import pstats
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from kiel_drake.behaviors.description import Behaviour

__all__ = ["SceneRun", "profile_breakdown", "run", "print_rows", "main"]

_PACKAGE = Path(__file__).resolve().parents[1]
_VISION_DIRS = (_PACKAGE / "vision", _PACKAGE / "learning")
_SYSTEMS_DIR = _PACKAGE / "systems"
_CAMERA_FILE = _SYSTEMS_DIR / "camera.py"


@dataclass
class SceneRun:
    """What one scene's loop reports besides its profile."""

    sim_time: float
    figures: str
    extra: dict = field(default_factory=dict)


# --------------------------------------------------------------------------- scenes
#: What each behaviour's evaluation trial shows the cameras (for the rows' description).
DESCRIPTIONS = {
    "pick-place": "one block, overhead 512x512",
    "arrange": "the relation's objects + distractors, overhead 512x512",
    "boundary": "random objects, snake + following, overhead 512x512",
    "spanner": "screw + spanner, stereo 2 x 512x512",
    "fridge": "cabinet + obstacles, eye-in-hand camera",
}


def _scene(behaviour: Behaviour, folder: Path, seed: int, log) -> Callable[[], SceneRun]:
    """One evaluation trial of ``behaviour`` (its knowledge learned once into ``folder``),
    the loop built before profiling starts."""
    spec = behaviour.evaluation
    assert spec is not None
    scenario = behaviour.load_scenario(None, ())
    knowledge = spec.prepare(folder / behaviour.key, scenario=scenario, seed=seed, log=log)
    runner = spec.make_runner(scenario, knowledge)

    def trial() -> SceneRun:
        row = runner.run_trial(seed)
        figures = "ok" if row.get("success") else f"FAILED: {str(row.get('reason'))[:40]}"
        return SceneRun(sim_time=float(row.get("sim_s", float("nan"))), figures=figures,
                        extra=row)

    return trial


def _scenes() -> dict[str, tuple[str, Behaviour]]:
    from kiel_drake.behaviors.registry import BEHAVIOURS

    return {b.key: (DESCRIPTIONS.get(b.name, b.summary), b) for b in BEHAVIOURS
            if b.evaluation is not None}


# --------------------------------------------------------------------------- profile
@functools.cache
def _classes_of(filename: str) -> tuple[tuple[int, int, str], ...]:
    """(first line, last line, class name) of every class in a source file."""
    try:
        tree = ast.parse(Path(filename).read_text(encoding="utf-8"))
    except (OSError, SyntaxError, ValueError):
        return ()
    return tuple((n.lineno, n.end_lineno or n.lineno, n.name) for n in ast.walk(tree)
                 if isinstance(n, ast.ClassDef))


def _qualified(key: tuple[str, int, str]) -> str:
    """``module.Class.method`` of a profile key (file, line, function)."""
    filename, line, name = key
    path = Path(filename)
    inside = [c for c in _classes_of(filename) if c[0] <= line <= c[1]]
    owner = f"{min(inside, key=lambda c: c[1] - c[0])[2]}." if inside else ""
    return f"{path.stem}.{owner}{name}"


def _under(filename: str, folders: tuple[Path, ...]) -> bool:
    if filename.startswith("~") or filename.startswith("<"):
        return False
    path = Path(filename).resolve()
    return any(folder in path.parents for folder in folders)


def _is_camera_reading_rgba(key: tuple[str, int, str]) -> bool:
    """A method of :class:`~kiel_drake.systems.camera.GreyCamera` (it evaluates the RGBA
    image, which renders it)."""
    return (not key[0].startswith("~") and Path(key[0]).resolve() == _CAMERA_FILE
            and _qualified(key).startswith("camera.GreyCamera."))


def _is_cv2(key: tuple[str, int, str]) -> bool:
    import cv2

    filename, _, name = key
    return filename == "~" and name.startswith("<") and name.endswith(">") and \
        " " not in name and hasattr(cv2, name[1:-1])


def profile_breakdown(stats: pstats.Stats) -> dict:
    """Split a profile of a closed loop into simulation, render, vision, Python, physics."""
    raw = stats.stats  # type: ignore[attr-defined]
    sim_keys = [k for k in raw if k[0] == "~" and "pydrake.systems.analysis" in k[2]
                and ("AdvanceTo" in k[2] or "Initialize" in k[2])]
    sim_wall = sum(raw[k][3] for k in sim_keys)
    callbacks: dict[str, list[float]] = {}
    python_total = 0.0
    for key, (_, _, _, _, callers) in raw.items():
        if key[0] == "~":
            continue
        for caller in sim_keys:
            if caller in callers:
                calls, _, _, cumulative = callers[caller][:4]
                python_total += cumulative
                entry = callbacks.setdefault(_qualified(key), [0, 0.0])
                entry[0] += calls
                entry[1] += cumulative
    render = frames = 0.0
    vision = 0.0
    for key, (_, _, _, _, callers) in raw.items():
        if key[0] == "~" and key[2] == "<built-in method pydrake.systems.framework.Eval>":
            for caller, (calls, _, _, cumulative) in callers.items():
                if _is_camera_reading_rgba(caller):
                    render += cumulative
                    frames += calls
        elif _under(key[0], _VISION_DIRS):
            vision += sum(v[3] for c, v in callers.items()
                          if not _under(c[0], _VISION_DIRS))
        elif _is_cv2(key):
            vision += sum(v[3] for c, v in callers.items() if _under(c[0], (_SYSTEMS_DIR,)))
    top = sorted(callbacks.items(), key=lambda kv: -kv[1][1])
    return {
        "sim_wall_s": sim_wall,
        "physics_s": max(sim_wall - python_total, 0.0),
        "render_s": render,
        "frames": int(frames),
        "vision_s": vision,
        "python_s": max(python_total - render - vision, 0.0),
        "callbacks": [(name, int(n), t) for name, (n, t) in top],
    }


def run(scenes: list[str] | None = None, *, seed: int = 0,
        knowledge: str | Path = "kiel_out/bench_sim_knowledge", log=print
        ) -> tuple[list[dict], list[dict]]:
    """Run each scene's loop once under cProfile; (rows, top-callback rows)."""
    from tqdm import tqdm

    known = _scenes()
    names = list(known) if not scenes else list(scenes)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"unknown scene(s) {', '.join(unknown)} (known: {', '.join(known)})")
    folder = Path(knowledge)
    folder.mkdir(parents=True, exist_ok=True)
    rows, top_rows = [], []
    for name in tqdm(names, desc="bench sim", unit="scene", leave=False):
        description, behaviour = known[name]
        t0 = time.perf_counter()
        loop = _scene(behaviour, folder, seed, log)
        prepare_s = time.perf_counter() - t0
        t0, cpu0 = time.perf_counter(), time.process_time()
        result = loop()
        wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
        profiler = cProfile.Profile()
        profiler.enable()
        try:
            loop()
        finally:
            profiler.disable()
        parts = profile_breakdown(pstats.Stats(profiler))
        profiled = parts["sim_wall_s"]
        share = {key: 100.0 * parts[key] / profiled if profiled > 0 else float("nan")
                 for key in ("physics_s", "render_s", "vision_s", "python_s")}
        rows.append({
            "scene": name,
            "sim_s": result.sim_time,
            "wall_s": wall,
            "rtf": result.sim_time / wall if wall > 0 else float("inf"),
            "cpu_rtf": result.sim_time / cpu if cpu > 0 else float("inf"),
            "physics_%": share["physics_s"],
            "render_%": share["render_s"],
            "frames": parts["frames"],
            "vision_%": share["vision_s"],
            "python_%": share["python_s"],
            "figures": result.figures,
        })
        log(f"{name} ({description}; knowledge {prepare_s:.0f} s): "
            f"{result.sim_time:.1f} s simulated in {wall:.1f} s ({profiled:.1f} s profiled), "
            f"{result.figures}")
        for callback, calls, seconds in parts["callbacks"][:4]:
            top_rows.append({"scene": name, "python callback": callback, "calls": calls,
                             "s": seconds})
    return rows, top_rows


def print_rows(rows: list[dict], top_rows: list[dict]) -> None:
    from kiel_drake.behaviors.description import format_table

    print("\nbench sim: closed loops, real-time factor (target: pick_place >= 3.0, others "
          ">= 1.5); where the time goes, in per cent of a second, profiled run")
    print(format_table(rows))
    print("\nslowest Python callbacks in the profiled run (cumulative, nested work included)")
    print(format_table(top_rows))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m kiel_drake.benchmarks.sim",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="",
                        help="comma-separated subset of the behaviours (default: all)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--knowledge", default="kiel_out/bench_sim_knowledge")
    args = parser.parse_args(argv)
    scenes = [s.strip().replace("-", "_") for s in args.only.split(",") if s.strip()]
    try:
        rows, top = run(scenes, seed=args.seed, knowledge=args.knowledge)
    except ValueError as err:
        print(f"error: {err}")
        return 2
    print_rows(rows, top)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
