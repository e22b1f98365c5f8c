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
import time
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
        print_table(rows[-1:], title=None if k else "pick-place (block pose given)")
        if result.final_image is not None:
            write_png(out / f"pick_place_seed{seed}_final.png", result.final_image)
    if len(rows) > 1:
        pos = np.array([r["position_error_mm"] for r in rows])
        rot = np.array([r["rotation_error_deg"] for r in rows])
        print_table(rows, title=f"\npick-place over {len(rows)} seeds")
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


BEHAVIOURS: dict[str, tuple[str, Callable]] = {
    "pick-place": ("pick a block at a given pose and place it at a given pose", run_pick_place),
}


# --------------------------------------------------------------------------- bench
def bench_sim(args) -> int:
    from kiel_drake.behaviors.pick_place import run_pick_place as episode

    rows = []
    for k in range(args.trials):
        start = time.perf_counter()
        result = episode(seed=args.seed + k, scenario=_scenario(args))
        rows.append({
            "seed": args.seed + k,
            "camera": "512x512 @ 10 Hz",
            "sim_s": result.sim_time,
            "wall_s": result.wall_time,
            "realtime_factor": result.realtime_factor,
            "build_and_run_s": time.perf_counter() - start,
        })
    print_table(rows, title="bench sim: pick-place episode, real-time factor (target >= 1.0)")
    return 0


def _bench_module(name: str) -> Callable:
    def run(args) -> int:
        import importlib

        module = importlib.import_module(f"kiel_drake.benchmarks.{name}")
        rows = module.run(seed=args.seed)
        module.print_rows(rows)
        return 0

    return run


BENCHES: dict[str, tuple[str, Callable]] = {
    "sim": ("real-time factor of the pick-place episode with a 512x512 camera", bench_sim),
}
for _name, _text in (
    ("recognition", "turning-function recogniser vs Hu moments, accuracy and speed"),
    ("snake", "snake rules vs scikit-image active_contour"),
    ("rbf", "HME reconstruction and IK mixture"),
    ("tracking", "gripper tracking rate"),
):
    if (Path(__file__).parent / "benchmarks" / f"{_name}.py").is_file():
        BENCHES[_name] = (_text, _bench_module(_name))


# --------------------------------------------------------------------------- main
def _parser() -> argparse.ArgumentParser:
    behaviours = "\n".join(f"  {k:12s} {v[0]}" for k, v in BEHAVIOURS.items())
    benches = "\n".join(f"  {k:12s} {v[0]}" for k, v in BENCHES.items())
    parser = argparse.ArgumentParser(
        prog="kiel-drake",
        description="The vision-based manipulator behaviours of Kiel report 9901 on Drake.",
        epilog=f"behaviours (kiel-drake run NAME):\n{behaviours}\n\n"
        f"benchmarks (kiel-drake bench NAME):\n{benches}",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="{run,bench}")
    run = sub.add_parser("run", help="run a behaviour on its default scene")
    run.add_argument("behaviour", help=f"one of: {', '.join(BEHAVIOURS)}")
    run.add_argument("--meshcat", action="store_true", help="show the episode in Meshcat")
    run.add_argument("--out", default="kiel_out", help="output folder (default ./kiel_out)")
    run.add_argument("--seed", type=int, default=0, help="random seed of the scene")
    run.add_argument("--trials", type=int, default=None,
                     help="number of seeds to run (pick-place default 10)")
    run.add_argument("--scenario", default=None, help="scenario YAML file")
    run.add_argument("--pick", default=None, help="pick-place: pick pose x,y,yaw")
    run.add_argument("--place", default=None, help="pick-place: place pose x,y,yaw")
    bench = sub.add_parser("bench", help="benchmark a stage and print the figures")
    bench.add_argument("name", help=f"one of: {', '.join(BENCHES)}")
    bench.add_argument("--seed", type=int, default=0)
    bench.add_argument("--trials", type=int, default=1)
    bench.add_argument("--scenario", default=None, help="scenario YAML file")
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
