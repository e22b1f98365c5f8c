"""Figures of a refrigerator episode (report Fig. 25, 26, 29 and the hand's path).

Each function draws on a new ``matplotlib.figure.Figure`` (no backend is chosen here, no
pyplot state) from what the episode actually ran: its arrangement, its observation, its
final force field and its path. :func:`write_figures` writes them through
:func:`kiel_drake.io.write_figure` and returns the files in page order.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from kiel_drake.behaviors.fridge import scene
from kiel_drake.behaviors.fridge.measurement import FridgeResult
from kiel_drake.behaviors.fridge.schema import FridgeScenario
from kiel_drake.io import write_figure
from kiel_drake.planning.force_field import ForceField, explore, navigate

__all__ = ["corners_figure", "reconstruction_figure", "force_field_figure", "hand_path_figure",
           "exploration_figure", "write_figures", "FIGURE_FILES"]

#: File names of the figures, in page order.
FIGURE_FILES = ("fridge_corners.png", "fridge_reconstruction_xz.png", "fridge_force_field.png",
                "fridge_exploration.png", "fridge_hand_path.png")
_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
            "tab:pink", "tab:olive", "tab:cyan")


def _objects(scenario: FridgeScenario, result: FridgeResult) -> list[tuple[str, np.ndarray]]:
    """(label, footprint) of the goal G and the obstacles H1, H2, ... as they were placed."""
    a = result.arrangement
    items = [("G", a.goal)] + [(f"H{i + 1}", o) for i, o in enumerate(a.obstacles)]
    return [(label, scene.footprint(scenario.kind(p.kind), p)) for label, p in items]


def corners_figure(result: FridgeResult) -> Figure | None:
    """Fig. 25: SUSAN corners (white dots) in the near image of the first sensing pair."""
    obs = result.observation
    if obs.first_near is None:
        return None
    fig = Figure(figsize=(5.2, 5.4))
    ax = fig.add_subplot()
    ax.imshow(obs.first_near, cmap="gray", vmin=0, vmax=255)
    if len(obs.first_corners):
        ax.scatter(obs.first_corners[:, 0], obs.first_corners[:, 1], s=6, c="white")
    ax.set_title(f"Fig. 25: {len(obs.first_corners)} SUSAN corners (eye-in-hand camera)")
    ax.axis("off")
    fig.tight_layout()
    return fig


def reconstruction_figure(scenario: FridgeScenario, result: FridgeResult) -> Figure:
    """Fig. 26: reconstructed obstacle points, world x (depth) over y, by nearest object."""
    fig = Figure(figsize=(6, 5))
    ax = fig.add_subplot()
    objects = _objects(scenario, result)
    centres = np.array([o.mean(axis=0) for _, o in objects])
    pts = result.observation.points
    if len(pts):
        nearest = np.argmin(np.linalg.norm(pts[:, None, :2] - centres[None], axis=2), axis=1)
        for k, (label, _) in enumerate(objects):
            mask = nearest == k
            if mask.any():
                ax.scatter(pts[mask, 1], pts[mask, 0], s=8, c=_COLOURS[k % len(_COLOURS)],
                           label=f"{label} (reconstructed)")
    for k, (label, outline) in enumerate(objects):
        ax.add_patch(Polygon(outline[:, ::-1], closed=True, fill=False, ls="--",
                             ec=_COLOURS[k % len(_COLOURS)]))
        ax.text(centres[k, 1], centres[k, 0], label, ha="center", va="center")
    shelf = scenario.shelf
    ax.set_xlim(0.5 * shelf.width, -0.5 * shelf.width)  # camera X to the right: world −y
    ax.set_ylim(min(result.arrangement.start[0], shelf.front) - 0.05, shelf.front + shelf.depth)
    ax.set_xlabel("world y (m)  [camera X]")
    ax.set_ylabel("world x (m)  [camera Z, depth]")
    ax.legend(fontsize=7)
    ax.set_title(f"Fig. 26: {len(pts)} reconstructed points (dashed: true objects)")
    fig.tight_layout()
    return fig


def force_field_figure(scenario: FridgeScenario, result: FridgeResult,
                       starts: Sequence[np.ndarray] = ()) -> Figure:
    """Fig. 29: the final field at grasp height, the repellers near it, the closed-loop path
    and paths from ``starts`` through the same field (§4.5: repeated navigation)."""
    ff = result.field
    goal = scene.goal_position(scenario, result.arrangement)
    objects = _objects(scenario, result)
    xs = [result.arrangement.start[0], *(s[0] for s in starts)]
    far = max(o[:, 0].max() for _, o in objects)
    xlim = (min(xs) - 0.06, min(max(goal[0] + 0.09, far + 0.02),
                                scenario.shelf.front + scenario.shelf.depth))
    ys = np.concatenate([o[:, 1] for _, o in objects] + [[s[1] for s in starts]
                                                         + [result.arrangement.start[1]]])
    ylim = (min(-0.25, ys.min() - 0.05), max(0.25, ys.max() + 0.05))
    P, V = ff.sample_grid(xlim, ylim, n=(28, 30), axes=(0, 1), fixed=goal)
    mag = np.linalg.norm(V, axis=2, keepdims=True)
    V = V * np.minimum(mag, 2.0 * ff.alpha) / np.maximum(mag, 1e-12)  # clipped for display
    fig = Figure(figsize=(6, 5.5))
    ax = fig.add_subplot()
    ax.quiver(P[..., 1], P[..., 0], V[..., 1], V[..., 0], scale=60, width=0.002)
    R = ff.repellers
    if len(R):
        near = np.abs(R[:, 2] - goal[2]) < 0.06
        ax.scatter(R[near, 1], R[near, 0], s=6, c="r", label="repellers (|dz| < 6 cm)")
    for _, outline in objects:
        ax.add_patch(Polygon(outline[:, ::-1], closed=True, fill=False, ls="--", ec="0.4"))
    ax.scatter([goal[1]], [goal[0]], marker="*", s=120, c="b", label="goal")
    ax.scatter([ff.goal[1]], [ff.goal[0]], marker="+", s=80, c="b", label="pre-goal")
    if len(result.path):
        ax.plot(result.path[:, 1], result.path[:, 0], "g-", lw=2, label="hand path (closed loop)")
    for k, start in enumerate(starts):
        run = navigate(np.asarray(start, dtype=float), ff.goal, field=ff, step_length=0.01,
                       max_steps=400, seed=1)
        ax.plot(run.path[:, 1], run.path[:, 0], "c-", lw=1,
                label="from other starts (same field)" if k == 0 else None)
    ax.set_xlim(ylim[1], ylim[0])
    ax.set_ylim(*xlim)
    ax.set_xlabel("world y (m)")
    ax.set_ylabel("world x (m)")
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title("Fig. 29: force field at grasp height; paths from several starts")
    fig.tight_layout()
    return fig


def exploration_figure(scenario: FridgeScenario, result: FridgeResult,
                       starts: Sequence[np.ndarray] = ()) -> Figure:
    """Fig. 29 and the global exploration of §4.5: the attractor field of the goal (left), the
    repeller fields of the obstacle points seen (middle), their sum after navigating again
    from several starts (right: "the navigation is repeated for different starting
    positions and thus an overall force vector field is constructed"), with those paths."""
    ff = result.field
    goal = scene.goal_position(scenario, result.arrangement)
    start = np.asarray(result.arrangement.start, dtype=float)
    if not len(starts):
        starts = [[start[0], y, start[2]] for y in np.linspace(-0.2, 0.2, 7)]
    starts = np.array([np.clip(s, ff.goal - [0.3, 0.21, 0.1], ff.goal + [0.0, 0.21, 0.1])
                       for s in np.asarray(starts, dtype=float)])
    runs = explore(ff, starts, step_length=0.01, max_steps=300, seed=1,
                   choose_sides=ff.circulation > 0)
    overall = runs.field
    xlim = (min(float(starts[:, 0].min()), start[0]) - 0.04, goal[0] + 0.1)
    ylim = (-0.25, 0.25)
    attractor = ForceField(ff.goal, alpha=ff.alpha, clearance=ff.clearance,
                           inaccuracy=ff.inaccuracy)
    P, Va = attractor.sample_grid(xlim, ylim, n=(22, 24), fixed=goal)
    _, Vo = overall.sample_grid(xlim, ylim, n=(22, 24), fixed=goal)
    Vr = Vo - Va
    fig = Figure(figsize=(13.5, 5))
    titles = ("attractor field of the goal (eq. 14)",
              f"repeller fields of {len(ff.repellers)} points (eq. 16)",
              f"sum after {len(starts)} navigations ({len(overall.virtual_repellers)} "
              "virtual)")
    objects = _objects(scenario, result)
    for k, (V, title) in enumerate(zip((Va, Vr, Vo), titles, strict=True)):
        ax = fig.add_subplot(1, 3, k + 1)
        mag = np.linalg.norm(V, axis=2, keepdims=True)
        V = V * np.minimum(mag, 2.0 * ff.alpha) / np.maximum(mag, 1e-12)
        ax.quiver(P[..., 1], P[..., 0], V[..., 1], V[..., 0], scale=50, width=0.003)
        for _, outline in objects:
            ax.add_patch(Polygon(outline[:, ::-1], closed=True, fill=False, ls="--",
                                 ec="0.5"))
        ax.scatter([ff.goal[1]], [ff.goal[0]], marker="+", s=80, c="b")
        if k == 2:
            for j, run in enumerate(runs.runs):
                ax.plot(run.path[:, 1], run.path[:, 0], "-", lw=1.5,
                        c="g" if run.reached else "r",
                        label=("reached" if run.reached else "not reached") if j in (
                            0, len(runs.runs) - 1) else None)
            ax.scatter(starts[:, 1], starts[:, 0], c="k", s=12, label="starts")
            ax.legend(fontsize=7, loc="lower left")
        ax.set_xlim(ylim[1], ylim[0])
        ax.set_ylim(*xlim)
        ax.set_xlabel("world y (m)")
        if k == 0:
            ax.set_ylabel("world x (m)")
        ax.set_title(title, fontsize=9)
    fig.suptitle("Fig. 29: attractor, repellers, their sum; global exploration (§4.5)")
    fig.tight_layout()
    return fig


def hand_path_figure(scenario: FridgeScenario, result: FridgeResult) -> Figure:
    """The commanded hand path seen from the side (x, z), with the shelf and the goal."""
    goal = scene.goal_position(scenario, result.arrangement)
    fig = Figure(figsize=(6, 4))
    ax = fig.add_subplot()
    if len(result.path):
        ax.plot(result.path[:, 0], result.path[:, 2], "g.-", label="commanded hand (x, z)")
    ax.axhline(scenario.shelf.top, c="k", lw=1, label="shelf top")
    ax.scatter([goal[0]], [goal[2]], marker="*", s=120, c="b", label="goal")
    ax.set_xlabel("world x (m)")
    ax.set_ylabel("world z (m)")
    ax.legend(fontsize=7)
    ax.set_title("hand path (side view)")
    fig.tight_layout()
    return fig


def write_figures(out: Path, scenario: FridgeScenario, result: FridgeResult,
                  starts: Sequence[np.ndarray] = ()) -> list[Path]:
    """Write the figures under ``out`` (Fig. 25 only when a pair was sensed)."""
    out = Path(out)
    figures = [corners_figure(result), reconstruction_figure(scenario, result),
               force_field_figure(scenario, result, starts),
               exploration_figure(scenario, result), hand_path_figure(scenario, result)]
    return [write_figure(out / name, fig, dpi=90)
            for name, fig in zip(FIGURE_FILES, figures, strict=True) if fig is not None]
