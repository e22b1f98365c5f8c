"""``kiel-drake bench sim``: real-time factor of every behaviour's closed loop, and where the
wall time goes.

One row per behaviour scene, each the behaviour's own closed-loop Diagram run by Drake's
``Simulator`` through its public function:

=============  ==================================================================
pick_place     :func:`kiel_drake.behaviors.pick_place.run_pick_place` (overhead 512²)
arrange        :func:`kiel_drake.behaviors.arrange.apply_relation` on a random scene
               with the distractors (``beside``)
boundary       :func:`kiel_drake.behaviors.boundary.run_episode` on the ``arch`` scene,
               snake then following
spanner        :func:`kiel_drake.behaviors.spanner.apply_trajectory` (two cameras)
fridge         :func:`kiel_drake.behaviors.fridge.run_episode` (eye-in-hand camera)
=============  ==================================================================

Learned knowledge the loops need (model library, calibrations, relations, trajectory
structure, HME and IK mixture) is learned once into ``knowledge`` and reused; its time is
not in the rows.

Each loop runs once under :mod:`cProfile`. The profile is split into

* ``wall_s``: time inside ``Simulator.AdvanceTo``/``Initialize`` (``rtf``, the real-time
  factor, is simulated seconds over this); ``cpu_rtf`` is simulated seconds over the
  process's CPU time for the whole call (building included; the renderer's threads count
  too), a figure that other programs on a shared machine disturb less;
* ``render_s``: the RGBA camera images evaluated by the cameras' GreyCamera (the VTK
  render happens in that evaluation); ``frames`` counts them. The station renders only
  when a system evaluates an image (:func:`kiel_drake.robot.station.build_station` has no
  LCM image publisher); a render requested from C++ alone would be counted in physics;
* ``vision_s``: the image processing called from the LeafSystems (:mod:`kiel_drake.vision`,
  :mod:`kiel_drake.learning`, OpenCV calls made by :mod:`kiel_drake.systems`), renders
  excluded;
* ``python_s``: the rest of the Python LeafSystem callbacks (controllers, planners,
  sequencers, the gravity compensation, measuring monitors);
* ``physics_s``: the rest of ``AdvanceTo``: MultibodyPlant with SAP and hydroelastic contact,
  SceneGraph and Drake's C++ systems and event dispatch.

Profiling adds a little to the Python share (a few per cent of the wall time).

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

import numpy as np

__all__ = ["SCENES", "SceneRun", "profile_breakdown", "run", "print_rows", "main"]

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


# --------------------------------------------------------------------------- knowledge
def _arrange_knowledge(folder: Path, log):
    from kiel_drake.behaviors.arrange import prepare

    return prepare(folder / "arrange", reuse=True, log=log, tasks=("beside",))


def _boundary_calibration(folder: Path, log):
    from kiel_drake.behaviors.arrange import build_models, calibrate_from_snapshots
    from kiel_drake.vision.plane import PlaneCalibration

    path = folder / "boundary" / "plane_calibration.json"
    if path.is_file():
        return PlaneCalibration.load(path)
    library, _ = build_models(names=["calibration_block"])
    calibration = calibrate_from_snapshots(library, height_model=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    calibration.save(path)
    log(f"boundary: plane calibration saved to {path}")
    return calibration


def _spanner_knowledge(folder: Path, log):
    from kiel_drake.behaviors.spanner import (
        DEMO_POSE,
        calibrate,
        demonstrate,
        learn,
        spanner_scenario,
    )
    from kiel_drake.planning.trajectory import TrajectoryStructure
    from kiel_drake.vision.stereo import StereoCalibration

    cal_path = folder / "spanner" / "stereo_calibration.kd"
    structure_path = folder / "spanner" / "trajectory_structure.kd"
    if cal_path.is_file() and structure_path.is_file():
        return StereoCalibration.load(cal_path), TrajectoryStructure.load(structure_path)
    empty = spanner_scenario(None)
    q0 = np.asarray(empty.q0, float)
    log("spanner: stereo calibration and demonstration (once) ...")
    calibration = calibrate(empty, q0).calibration
    demo = demonstrate(spanner_scenario(DEMO_POSE), DEMO_POSE, calibration, q0)
    structure = learn(demo).smoothed
    cal_path.parent.mkdir(parents=True, exist_ok=True)
    calibration.save(cal_path)
    structure.save(structure_path)
    log(f"spanner: calibration and trajectory structure saved in {cal_path.parent}")
    return calibration, structure


def _fridge_knowledge(folder: Path, log):
    from kiel_drake.behaviors.fridge import prepare

    return prepare(folder / "fridge", seed=0, reuse=True, log=log)


# --------------------------------------------------------------------------- scenes
def _pick_place(folder: Path, seed: int, log) -> Callable[[], SceneRun]:
    from kiel_drake.behaviors.pick_place import run_pick_place

    def loop() -> SceneRun:
        r = run_pick_place(seed=seed)
        return SceneRun(r.sim_time, f"{r.position_error_mm:.2f} mm {r.rotation_error_deg:.2f} "
                        f"deg{'' if r.lifted else ' NOT LIFTED'}")

    return loop


def _arrange(folder: Path, seed: int, log) -> Callable[[], SceneRun]:
    from kiel_drake.behaviors.arrange import TASKS, apply_relation, random_scene

    setup = _arrange_knowledge(folder, log)
    # nominal relation of the scripted demonstration (measures the error roughly; the
    # demonstration's own ground truth is a fraction of a millimetre from it)
    truth = TASKS["beside"].relative
    objects = random_scene(seed, truth, task="beside")

    def loop() -> SceneRun:
        r = apply_relation(setup.library, setup.calibration, setup.relations, objects, truth,
                           seed=seed, task="beside")
        state = "ok" if r.ok else "FAILED"
        return SceneRun(r.sim_time, f"{state} {r.position_error_mm:.2f} mm "
                        f"{r.rotation_error_deg:.2f} deg", {"objects": len(objects)})

    return loop


def _boundary(folder: Path, seed: int, log) -> Callable[[], SceneRun]:
    from kiel_drake.behaviors.boundary import run_episode, scene

    calibration = _boundary_calibration(folder, log)
    spec = scene("arch")

    def loop() -> SceneRun:
        r = run_episode(spec, calibration, seed=seed)
        return SceneRun(r.sim_time, f"{'ok' if r.ok else 'FAILED'} snake "
                        f"{r.snake_mean_px:.2f} px path {r.path_rms_mm:.2f} mm")

    return loop


def _spanner(folder: Path, seed: int, log) -> Callable[[], SceneRun]:
    from kiel_drake.behaviors.spanner import application_pose, apply_trajectory

    calibration, structure = _spanner_knowledge(folder, log)
    pose = application_pose(seed)

    def loop() -> SceneRun:
        a = apply_trajectory(structure, calibration, pose)
        dev = float(a.path_deviation.max()) * 1000 if len(a.path_deviation) else float("nan")
        return SceneRun(a.sim_time, f"{a.message} turn {np.degrees(a.screw_turn):.1f} deg "
                        f"dev {dev:.2f} mm")

    return loop


def _fridge(folder: Path, seed: int, log) -> Callable[[], SceneRun]:
    from kiel_drake.behaviors.fridge import default_layout, run_episode

    knowledge = _fridge_knowledge(folder, log)
    layout = default_layout()

    def loop() -> SceneRun:
        r = run_episode(knowledge, layout, seed=seed)
        return SceneRun(r.sim_time, f"{'reached' if r.reached else 'NOT REACHED'} "
                        f"{r.goal_error_mm:.1f} mm{' lifted' if r.lifted else ''}")

    return loop


#: scene name -> (description, factory(knowledge folder, seed, log) -> loop callable)
SCENES: dict[str, tuple[str, Callable]] = {
    "pick_place": ("one block, overhead 512x512", _pick_place),
    "arrange": ("5 objects (2 + 3 distractors), overhead 512x512", _arrange),
    "boundary": ("arch, snake + following, overhead 512x512", _boundary),
    "spanner": ("screw + spanner, stereo 2 x 512x512", _spanner),
    "fridge": ("cabinet + 3 cans, eye-in-hand 832x832", _fridge),
}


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

    names = list(SCENES) if not scenes else list(scenes)
    unknown = [n for n in names if n not in SCENES]
    if unknown:
        raise ValueError(f"unknown scene(s) {', '.join(unknown)} (known: {', '.join(SCENES)})")
    folder = Path(knowledge)
    rows, top_rows = [], []
    for name in tqdm(names, desc="bench sim", unit="scene", leave=False):
        description, factory = SCENES[name]
        t0 = time.perf_counter()
        loop = factory(folder, seed, log)
        prepare_s = time.perf_counter() - t0
        profiler = cProfile.Profile()
        t0, cpu0 = time.perf_counter(), time.process_time()
        profiler.enable()
        try:
            result = loop()
        finally:
            profiler.disable()
        total, cpu = time.perf_counter() - t0, time.process_time() - cpu0
        parts = profile_breakdown(pstats.Stats(profiler))
        wall = parts["sim_wall_s"]
        rows.append({
            "scene": name,
            "sim_s": result.sim_time,
            "wall_s": wall,
            "rtf": result.sim_time / wall if wall > 0 else float("inf"),
            "cpu_rtf": result.sim_time / cpu if cpu > 0 else float("inf"),
            "physics_s": parts["physics_s"],
            "render_s": parts["render_s"],
            "frames": parts["frames"],
            "vision_s": parts["vision_s"],
            "python_s": parts["python_s"],
            "figures": result.figures,
        })
        log(f"{name} ({description}; knowledge {prepare_s:.0f} s): "
            f"{result.sim_time:.1f} s simulated in {wall:.1f} s (building and measuring "
            f"{total - wall:.1f} s), {result.figures}")
        for callback, calls, seconds in parts["callbacks"][:4]:
            top_rows.append({"scene": name, "python callback": callback, "calls": calls,
                             "s": seconds})
    return rows, top_rows


def print_rows(rows: list[dict], top_rows: list[dict]) -> None:
    from kiel_drake.behaviors.description import format_table

    print("\nbench sim: closed loops, real-time factor (target: pick_place >= 3.0, others "
          ">= 1.5); seconds of the wall time in the loop")
    print(format_table(rows))
    print("\nslowest Python callbacks (cumulative, nested work included)")
    print(format_table(top_rows))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python3 -m kiel_drake.benchmarks.sim",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="", help=f"comma-separated subset of {list(SCENES)}")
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
