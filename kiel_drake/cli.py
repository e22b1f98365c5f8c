"""The ``kiel-drake`` command: run a behaviour, benchmark a stage, evaluate over trials.

    kiel-drake run pick-place [--meshcat] [--out DIR] [--seed N] [--trials N]
    kiel-drake bench sim | recognition | snake | rbf | tracking
    kiel-drake --help

Bad input (unknown names, a missing or malformed scenario, an unreachable pose, a corrupt
knowledge file) ends with a one-line error and exit code 2, without a traceback; output files
are written atomically, so nothing is left half-written.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

__all__ = ["main", "print_table", "write_png"]


class CommandError(Exception):
    """An error to report in one line with exit code 2."""


def print_table(rows: Sequence[dict], title: str | None = None, file=None) -> None:
    """Print dict rows as an aligned text table (columns from the first row's keys)."""
    file = file or sys.stdout
    if title:
        print(title, file=file)
    if not rows:
        print("  (no rows)", file=file)
        return
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]

    def fmt(value) -> str:
        if isinstance(value, float):
            return f"{value:.3f}" if abs(value) < 1e4 else f"{value:.3g}"
        return str(value)

    cells = [[fmt(row.get(c, "")) for c in columns] for row in rows]
    widths = [max(len(c), *(len(r[i]) for r in cells)) for i, c in enumerate(columns)]
    print("  ".join(c.rjust(w) for c, w in zip(columns, widths, strict=True)), file=file)
    for r in cells:
        print("  ".join(v.rjust(w) for v, w in zip(r, widths, strict=True)), file=file)


def write_png(path: Path, image: np.ndarray) -> Path:
    """Write ``image`` as a PNG atomically (temporary file, then rename)."""
    import cv2

    ok, data = cv2.imencode(".png", image)
    if not ok:
        raise CommandError(f"cannot encode image for {path}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
        with os.fdopen(fd, "wb") as handle:
            handle.write(data.tobytes())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except OSError as err:
        raise CommandError(f"cannot write {path}: {err.strerror or err}") from None
    return path


def _parse_pose(text: str | None) -> tuple[float, float, float] | None:
    if text is None:
        return None
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise CommandError(f"a pose is x,y,yaw in metres and radians, got '{text}'") from None
    if len(values) != 3:
        raise CommandError(f"a pose is x,y,yaw in metres and radians, got '{text}'")
    return values  # type: ignore[return-value]


def _scenario(args):
    from kiel_drake.robot.station import load_scenario

    return load_scenario(args.scenario) if args.scenario else load_scenario()


def _meshcat(args):
    if not getattr(args, "meshcat", False):
        return None
    from pydrake.geometry import StartMeshcat

    return StartMeshcat()


# --------------------------------------------------------------------------- run
def run_pick_place(args) -> int:
    from kiel_drake.behaviors.pick_place import run_pick_place as episode

    pick, place = _parse_pose(args.pick), _parse_pose(args.place)
    out = Path(args.out)
    rows = []
    meshcat = _meshcat(args)
    for k in range(args.trials):
        seed = args.seed + k
        result = episode(pick, place, seed=seed, scenario=_scenario(args), meshcat=meshcat)
        rows.append({
            "seed": seed,
            "lifted": result.lifted,
            "position_error_mm": result.position_error_mm,
            "rotation_error_deg": result.rotation_error_deg,
            "sim_s": result.sim_time,
            "wall_s": result.wall_time,
            "realtime_factor": result.realtime_factor,
        })
        print(f"  seed {seed}: position error {result.position_error_mm:.2f} mm, rotation "
              f"error {result.rotation_error_deg:.2f} deg, real-time factor "
              f"{result.realtime_factor:.2f}", flush=True)
        if result.final_image is not None:
            write_png(out / f"pick_place_seed{seed}_final.png", result.final_image)
    if len(rows) > 1:
        pos = np.array([r["position_error_mm"] for r in rows])
        rot = np.array([r["rotation_error_deg"] for r in rows])
    print_table(rows, title=f"\npick-place (block pose given) over {len(rows)} seed(s)")
    if len(rows) > 1:
        print_table([{
            "trials": len(rows),
            "lifted": sum(r["lifted"] for r in rows),
            "pos_mean_mm": float(pos.mean()), "pos_max_mm": float(pos.max()),
            "rot_mean_deg": float(rot.mean()), "rot_max_deg": float(rot.max()),
            "target": "<= 2 mm, <= 1 deg",
        }], title="\nsummary")
    print(f"final overhead images in {out}/")
    ok = all(r["lifted"] and r["position_error_mm"] <= 2.0 and r["rotation_error_deg"] <= 1.0
             for r in rows)
    return 0 if ok else 1


def _arrange_setup(args, out: Path):
    from kiel_drake.behaviors import arrange

    knowledge = Path(args.knowledge) if args.knowledge else out / "knowledge"
    setup = arrange.prepare(knowledge, reuse=not args.relearn,
                            log=lambda m: print(m, flush=True), demonstrate_always=True)
    for name, demo in setup.demonstrations.items():
        hull_image = arrange.draw_scene(demo.before, arrange.recognise_image(demo.before,
                                                                             setup.library),
                                        demo.hull)
        write_png(out / f"arrange_demo_{name}_before.png", hull_image)
        write_png(out / f"arrange_demo_{name}_after.png",
                  arrange.draw_scene(demo.after, demo.recognitions_after))
        if demo.closing_images:
            import cv2

            write_png(out / f"arrange_demo_{name}_difference.png",
                      cv2.absdiff(demo.closing_images[0], demo.closing_images[1]))
    return setup


def _arrange_tasks(args) -> list[str]:
    from kiel_drake.behaviors.arrange import TASKS

    chosen = getattr(args, "relation", "both")
    return list(TASKS) if chosen == "both" else [chosen.replace("-", "_")]


def _arrange_trial(args, setup, seed: int, out: Path, task: str = "beside") -> dict:
    from kiel_drake.behaviors import arrange

    demo = setup.demonstrations[task]
    objects = arrange.random_scene(seed, demo.truth_relative, task=task)
    result = arrange.apply_relation(setup.library, setup.calibration, setup.relations, objects,
                                    demo.truth_relative, seed=seed, meshcat=_meshcat(args),
                                    task=task, truth_z=demo.truth_z)
    recognitions = result.arrangement.recognitions if result.arrangement else []
    hull = result.grasp_record.hull.hull if (result.grasp_record and result.grasp_record.hull
                                             ) else None
    write_png(out / f"arrange_{task}_seed{seed}_before.png",
              arrange.draw_scene(result.before, recognitions))
    write_png(out / f"arrange_{task}_seed{seed}_after.png",
              arrange.draw_scene(result.after, arrange.recognise_stacked_image(
                  result.after, setup.library), hull))
    return {
        "relation": task, "seed": seed, "success": result.ok, "picked": result.picked or "-",
        "distractor_picked": result.distractor_picked,
        "position_error_mm": result.position_error_mm,
        "rotation_error_deg": result.rotation_error_deg,
        "height_error_mm": result.height_error_mm,
        "grasp_check": result.grasp_ok, "checked_by": result.grasp_checked_by or "-",
        "wall_s": result.wall_time, "message": result.message,
    }


def _arrange_summary(rows: list[dict]) -> dict:
    done = [r for r in rows if r["picked"] != "-"]
    pos = np.array([r["position_error_mm"] for r in done]) if done else np.array([np.nan])
    rot = np.array([r["rotation_error_deg"] for r in done]) if done else np.array([np.nan])
    height = np.array([r["height_error_mm"] for r in done]) if done else np.array([np.nan])
    return {
        "relation": rows[0]["relation"] if rows else "-",
        "trials": len(rows), "succeeded": sum(r["success"] for r in rows),
        "distractor_picked": sum(r["distractor_picked"] for r in rows),
        "pos_mean_mm": float(pos.mean()), "pos_max_mm": float(pos.max()),
        "rot_mean_deg": float(rot.mean()), "rot_max_deg": float(rot.max()),
        "height_max_mm": float(height.max()),
        "checked_by_fingers": sum(r["checked_by"] == "fingers" for r in rows),
        "target": ">=19/20, <=2 mm mean (<=4 max), <=1 deg mean, no distractor",
    }


def run_arrange(args) -> int:
    out = Path(args.out)
    setup = _arrange_setup(args, out)
    rows = []
    for task in _arrange_tasks(args):
        for k in range(args.trials):
            rows.append(_arrange_trial(args, setup, args.seed + k, out, task))
            r = rows[-1]
            print(f"  {task}, seed {r['seed']}: {r['message']}; relation restored to "
                  f"{r['position_error_mm']:.2f} mm, {r['rotation_error_deg']:.2f} deg",
                  flush=True)
    print_table([{k: v for k, v in r.items() if k != "message"} for r in rows],
                title="\narrange: restored relation vs demonstrated (from ground truth)")
    if args.trials > 1:
        print_table([_arrange_summary([r for r in rows if r["relation"] == task])
                     for task in _arrange_tasks(args)], title="\nsummary")
    print(f"images in {out}/")
    return 0 if all(r["success"] for r in rows) else 1


def _helper_run(module: str) -> Callable:
    """``run`` for behaviour modules exposing ``cli_run(out, seed, log) -> (rows, ok)``."""

    def run(args) -> int:
        import importlib
        import inspect

        mod = importlib.import_module(f"kiel_drake.behaviors.{module}")
        kwargs = {"log": lambda m: print(m, flush=True)}
        if "meshcat" in inspect.signature(mod.cli_run).parameters:
            kwargs["meshcat"] = _meshcat(args)
        out = Path(args.out) / module
        rows, ok = mod.cli_run(out, args.seed, **kwargs)
        print_table(rows, title=f"\n{module}: measured")
        print(f"figures in {out}/")
        return 0 if ok else 1

    return run


BEHAVIOURS: dict[str, tuple[str, Callable]] = {
    "pick-place": ("pick a block at a given pose and place it at a given pose", run_pick_place),
    "arrange": ("chapter 1: learn a spatial relation by demonstration and restore it",
                run_arrange),
}
for _name, _module, _text in (
    ("boundary", "boundary", "chapter 2: snake boundary extraction and boundary following"),
    ("spanner", "spanner", "chapter 3: learn a spanner trajectory from stereo images"),
    ("fridge", "fridge", "chapter 4: navigate into a refrigerator with RBF networks"),
):
    if (Path(__file__).parent / "behaviors" / f"{_module}.py").is_file():
        BEHAVIOURS[_name] = (_text, _helper_run(_module))


def _helper_bench(module: str) -> Callable:
    def run(args) -> int:
        import importlib

        rows = importlib.import_module(f"kiel_drake.behaviors.{module}").cli_bench(args.seed)
        print_table(rows, title=f"bench {module}")
        return 0

    return run


# --------------------------------------------------------------------------- demo
def run_demo_command(args) -> int:
    from kiel_drake.demo import SECTIONS, run_demo, summary_rows

    only = None
    if args.only:
        only = [k.strip() for k in args.only.split(",") if k.strip()]
        unknown = sorted(set(only) - {s[0] for s in SECTIONS})
        if unknown:
            raise CommandError(f"unknown behaviour(s) {', '.join(unknown)} (known: "
                               f"{', '.join(s[0] for s in SECTIONS)})")
    sections, ok = run_demo(Path(args.out), only=only, record=not args.no_record,
                            log=lambda m: print(m, flush=True))
    print_table(summary_rows(sections), title="\ndemo summary")
    print(f"open {Path(args.out) / 'index.html'}")
    return 0 if ok else 1


# --------------------------------------------------------------------------- evaluate
def evaluate_arrange(args) -> int:
    out = Path(args.out) / "evaluate_arrange"
    setup = _arrange_setup(args, out)
    summaries, ok = [], True
    for task in _arrange_tasks(args):
        rows = []
        for k in range(args.trials):
            rows.append(_arrange_trial(args, setup, args.seed + k, out, task))
            r = rows[-1]
            print(f"  {task} trial {k + 1}/{args.trials} (seed {r['seed']}): "
                  f"{'ok' if r['success'] else 'FAILED'}, {r['position_error_mm']:.2f} mm, "
                  f"{r['rotation_error_deg']:.2f} deg", flush=True)
        print_table([{k: v for k, v in r.items() if k != "message"} for r in rows],
                    title=f"\nevaluate arrange ({task}): per trial")
        summary = _arrange_summary(rows)
        summaries.append(summary)
        ok = ok and (summary["succeeded"] >= int(np.ceil(0.95 * len(rows)))
                     and summary["distractor_picked"] == 0 and summary["pos_mean_mm"] <= 2.0
                     and summary["pos_max_mm"] <= 4.0 and summary["rot_mean_deg"] <= 1.0)
    print_table(summaries, title="\nsummary")
    return 0 if ok else 1


def _helper_evaluate(module: str) -> Callable:
    def run(args) -> int:
        import importlib

        mod = importlib.import_module(f"kiel_drake.behaviors.{module}")
        out = Path(args.out) / f"evaluate_{module}"
        rows, summary, ok = mod.cli_evaluate(out, args.trials, args.seed,
                                             log=lambda m: print(m, flush=True))
        print_table(rows, title=f"\nevaluate {module}: per trial")
        print_table([summary], title="\nsummary")
        return 0 if ok else 1

    return run


EVALUATIONS: dict[str, Callable] = {"arrange": evaluate_arrange}
if (Path(__file__).parent / "behaviors" / "fridge.py").is_file():
    EVALUATIONS["fridge"] = _helper_evaluate("fridge")


# --------------------------------------------------------------------------- bench
def bench_sim(args) -> int:
    from kiel_drake.benchmarks import sim

    sim.print_rows(*sim.run(seed=args.seed, knowledge=args.knowledge))
    return 0


def _bench_module(name: str) -> Callable:
    def run(args) -> int:
        import importlib

        module = importlib.import_module(f"kiel_drake.benchmarks.{name}")
        rows = module.run(seed=args.seed)
        module.print_rows(rows)
        return 0

    return run


def bench_snake(args) -> int:
    from kiel_drake.behaviors.boundary import cli_bench
    from kiel_drake.benchmarks.snake import print_rows

    print_rows(cli_bench(seed=args.seed))
    return 0


BENCHES: dict[str, tuple[str, Callable]] = {
    "sim": ("real-time factor of every behaviour's closed loop, where the time goes",
            bench_sim),
    "snake": ("snake rules vs scikit-image on rendered and synthetic images", bench_snake),
}
for _name, _module, _text in (
    ("recognition", "recognition_rendered",
     "recogniser vs Hu moments on Drake-rendered overhead images"),
    ("recognition-synthetic", "recognition", "the same on synthetic images (no Drake)"),
    ("snake-synthetic", "snake", "snake rules vs scikit-image on synthetic images"),
    ("rbf", "rbf", "HME reconstruction and IK mixture (synthetic calibration)"),
    ("tracking", "tracking", "gripper tracking rate and reference-point accuracy"),
):
    if (Path(__file__).parent / "benchmarks" / f"{_module}.py").is_file():
        BENCHES[_name] = (_text, _bench_module(_module))


for _name, _text in (("spanner", "stereo tracking rate and calibration on rendered images"),
                     ("fridge", "IK mixture vs Drake IK, HME reconstruction on rendered images")):
    if (Path(__file__).parent / "behaviors" / f"{_name}.py").is_file():
        BENCHES[_name] = (_text, _helper_bench(_name))


# --------------------------------------------------------------------------- main
def _parser() -> argparse.ArgumentParser:
    behaviours = "\n".join(f"  {k:12s} {v[0]}" for k, v in BEHAVIOURS.items())
    benches = "\n".join(f"  {k:12s} {v[0]}" for k, v in BENCHES.items())
    parser = argparse.ArgumentParser(
        prog="kiel-drake",
        description="The vision-based manipulator behaviours of Kiel report 9901 on Drake.",
        epilog=f"behaviours (kiel-drake run NAME):\n{behaviours}\n\n"
        f"evaluations (kiel-drake evaluate NAME): {', '.join(EVALUATIONS)}\n\n"
        f"benchmarks (kiel-drake bench NAME):\n{benches}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="{demo,run,evaluate,bench}")
    run = sub.add_parser("run", help="run a behaviour on its default scene")
    run.add_argument("behaviour", help=f"one of: {', '.join(BEHAVIOURS)}")
    run.add_argument("--meshcat", action="store_true", help="show the episode in Meshcat")
    run.add_argument("--out", default="kiel_out", help="output folder (default ./kiel_out)")
    run.add_argument("--seed", type=int, default=0, help="random seed of the scene")
    run.add_argument("--trials", type=int, default=None,
                     help="number of seeds to run (pick-place default 10)")
    run.add_argument("--scenario", default=None, help="scenario YAML file")
    run.add_argument("--knowledge", default=None,
                     help="arrange: folder of saved models/calibration (default OUT/knowledge)")
    run.add_argument("--relearn", action="store_true",
                     help="arrange: redo modelling and calibration even if saved")
    run.add_argument("--relation", choices=["beside", "on-top", "both"], default="both",
                     help="arrange: which demonstrated relation to restore (default both)")
    run.add_argument("--pick", default=None, help="pick-place: pick pose x,y,yaw")
    run.add_argument("--place", default=None, help="pick-place: place pose x,y,yaw")
    demo = sub.add_parser("demo", help="run every behaviour, write OUT/index.html")
    demo.add_argument("--out", default="kiel_out", help="output folder (default ./kiel_out)")
    demo.add_argument("--only", default=None,
                      help="comma-separated behaviours (pick_place,arrange,boundary,...)")
    demo.add_argument("--no-record", action="store_true",
                      help="skip the Meshcat recordings")
    evaluate = sub.add_parser("evaluate", help="evaluate a behaviour over random trials")
    evaluate.add_argument("behaviour", help=f"one of: {', '.join(EVALUATIONS)}")
    evaluate.add_argument("--trials", type=int, default=20)
    evaluate.add_argument("--seed", type=int, default=100)
    evaluate.add_argument("--out", default="kiel_out")
    evaluate.add_argument("--knowledge", default=None)
    evaluate.add_argument("--relearn", action="store_true")
    evaluate.add_argument("--meshcat", action="store_true")
    evaluate.add_argument("--relation", choices=["beside", "on-top", "both"], default="both",
                          help="arrange: beside (Fig. 4), on-top (z offset) or both")
    bench = sub.add_parser("bench", help="benchmark a stage and print the figures")
    bench.add_argument("name", help=f"one of: {', '.join(BENCHES)}")
    bench.add_argument("--seed", type=int, default=0)
    bench.add_argument("--trials", type=int, default=1)
    bench.add_argument("--scenario", default=None, help="scenario YAML file")
    bench.add_argument("--knowledge", default="kiel_out/bench_sim_knowledge",
                       help="bench sim: folder of learned knowledge (learned once if absent)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "run":
            if args.behaviour not in BEHAVIOURS:
                raise CommandError(
                    f"unknown behaviour '{args.behaviour}' (known: {', '.join(BEHAVIOURS)})"
                )
            if args.trials is None:
                args.trials = 10 if args.behaviour == "pick-place" else 1
            if args.trials < 1:
                raise CommandError("--trials must be at least 1")
            return BEHAVIOURS[args.behaviour][1](args)
        if args.command == "demo":
            return run_demo_command(args)
        if args.command == "evaluate":
            if args.behaviour not in EVALUATIONS:
                raise CommandError(f"unknown evaluation '{args.behaviour}' "
                                   f"(known: {', '.join(EVALUATIONS)})")
            if args.trials < 1:
                raise CommandError("--trials must be at least 1")
            return EVALUATIONS[args.behaviour](args)
        if args.name not in BENCHES:
            raise CommandError(f"unknown benchmark '{args.name}' (known: {', '.join(BENCHES)})")
        return BENCHES[args.name][1](args)
    except (CommandError, ValueError, FileNotFoundError) as err:
        print(f"kiel-drake: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("kiel-drake: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
