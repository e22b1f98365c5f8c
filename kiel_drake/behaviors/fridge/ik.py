"""IK mixture for the refrigerator behaviour (report §4.4): training data, Drake-IK baseline.

The hand approaches the refrigerator horizontally, its tool axis along world +x (flange
rotation R_WF = Ry(π/2): F z = world x, F y = world y, F x = world −z, so the finger plates
stand vertical and close horizontally on an upright can). For that one orientation the
mixture of :class:`~kiel_drake.learning.ik_mixture.IKMixture` maps the tool-centre-point
position G = (X, Y, Z) to the six joint angles Ω; it is trained from the RX90's closed-form
kinematics (:mod:`kiel_drake.robot.kinematics`, always the elbow-up branch nearest
:data:`Q_REF`) over :data:`WORKSPACE_LO` … :data:`WORKSPACE_HI`.

:func:`drake_ik` solves the same targets with Drake's ``InverseKinematics`` (position and
orientation constraints on the MultibodyPlant, default solver) for the side-by-side timing.
"""

from __future__ import annotations

import time
from functools import cache

import numpy as np
from pydrake.math import RotationMatrix

from kiel_drake.learning.ik_mixture import IKMixture, ik_accuracy_rows
from kiel_drake.robot.kinematics import (
    UnreachablePoseError,
    inverse_kinematics,
)
from kiel_drake.robot.tool_point import R_WF_HORIZONTAL, flange_pose_for_tcp, tcp_positions

__all__ = [
    "R_WF_APPROACH",
    "Q_REF",
    "WORKSPACE_LO",
    "WORKSPACE_HI",
    "LINK_DIAMETERS",
    "analytic_ik",
    "reachable",
    "ik_samples",
    "train_ik",
    "drake_ik",
    "ik_benchmark_rows",
]

#: Flange rotation of the horizontal approach (tool axis = world +x).
R_WF_APPROACH = R_WF_HORIZONTAL
#: Reference joint vector selecting the IK branch (elbow up, wrist flipped down).
Q_REF = np.array([0.0, 0.4, 1.5, 0.0, -0.35, 0.0])
#: The trained workspace of the tool centre point (box), metres.
WORKSPACE_LO = np.array([0.48, -0.22, 0.34])
WORKSPACE_HI = np.array([0.92, 0.22, 0.50])
#: Link diameters for the occupied-space check (Fig. 28): upper arm, forearm, wrist, hand.
LINK_DIAMETERS = np.array([0.16, 0.12, 0.07, 0.12])


def analytic_ik(p_tcp: np.ndarray, q_near: np.ndarray | None = None) -> np.ndarray:
    """Closed-form IK (nearest ``q_near``, default :data:`Q_REF`) of the approach pose."""
    return inverse_kinematics(flange_pose_for_tcp(p_tcp), Q_REF if q_near is None else q_near)[0]


def ik_samples(n: int, seed: int = 0, *, shrink: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Uniform TCP positions in the workspace and their analytic joint vectors (§4.4).

    ``shrink`` (fraction of the box size) keeps test samples away from the workspace border.
    """
    if int(n) < 1:
        raise ValueError(f"n must be positive, got {n!r}")
    rng = np.random.default_rng(seed)
    span = WORKSPACE_HI - WORKSPACE_LO
    P = rng.uniform(WORKSPACE_LO + shrink * span, WORKSPACE_HI - shrink * span, (int(n), 3))
    Q = np.array([analytic_ik(p) for p in P])
    return P, Q


def train_ik(n_samples: int = 12000, seed: int = 0, map_fn=None) -> IKMixture:
    """Train the §4.4 mixture (Z slices of RBF networks) on the RX90's analytic kinematics
    (``map_fn``: fit the slices' networks in parallel, :mod:`kiel_drake.learning.parallel`)."""
    P, Q = ik_samples(n_samples, seed)
    return IKMixture.fit(P, Q, n_slices=16, n_centres=60, seed=seed, map_fn=map_fn)


@cache
def _drake_ik_plant():
    from pydrake.common.yaml import yaml_load_typed
    from pydrake.multibody.parsing import ModelDirectives, Parser, ProcessModelDirectives
    from pydrake.multibody.plant import MultibodyPlant

    from kiel_drake.robot.package import add_package, models_dir

    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    add_package(parser)
    directives = yaml_load_typed(
        schema=ModelDirectives,
        filename=str(models_dir() / "scenes" / "rx90_with_gripper.dmd.yaml"),
    )
    ProcessModelDirectives(directives, plant, parser)
    plant.Finalize()
    return plant


def drake_ik(targets: np.ndarray, q_guess: np.ndarray | None = None) -> tuple[np.ndarray, list]:
    """Solve the approach pose for each target with Drake's ``InverseKinematics``.

    Position constraint (TCP frame at the target, exact) and orientation constraint (flange
    at :data:`R_WF_APPROACH`, exact), initial guess ``q_guess`` (default :data:`Q_REF`),
    the default solver chosen by ``pydrake.solvers.Solve``.

    Returns
    -------
    Q : ndarray (N, 6)
        Arm joint angles (NaN rows where the solver failed).
    seconds : list of float
        Wall time of each solve (constructing the program included).
    """
    from pydrake.multibody.inverse_kinematics import InverseKinematics
    from pydrake.solvers import Solve

    plant = _drake_ik_plant()
    context = plant.CreateDefaultContext()
    world = plant.world_frame()
    tcp = plant.GetFrameByName("tcp")
    flange = plant.GetFrameByName("gripper_body")
    guess = np.zeros(plant.num_positions())
    guess[:6] = Q_REF if q_guess is None else q_guess
    out, secs = [], []
    for p in np.atleast_2d(np.asarray(targets, dtype=float)):
        t0 = time.perf_counter()
        ik = InverseKinematics(plant, context)
        ik.AddPositionConstraint(tcp, np.zeros(3), world, p, p)
        ik.AddOrientationConstraint(world, R_WF_APPROACH, flange, RotationMatrix(), 0.0)
        prog = ik.get_mutable_prog()
        prog.SetInitialGuess(ik.q(), guess)
        result = Solve(prog)
        secs.append(time.perf_counter() - t0)
        out.append(result.GetSolution(ik.q())[:6] if result.is_success() else np.full(6, np.nan))
    return np.array(out), secs


def ik_benchmark_rows(seed: int = 0, n_compare: int = 200) -> list[dict]:
    """IK mixture on the RX90 (accuracy, speed) and Drake's IK on the same targets (§4.4)."""
    P, Q = ik_samples(12000, seed)
    Pt, Qt = ik_samples(1000, seed + 1, shrink=0.01)
    rows = ik_accuracy_rows(P, Q, tcp_positions, test_positions=Pt, test_joints=Qt,
                            fit_kwargs={"n_slices": 16, "n_centres": 60},
                            name="RX90 analytic, horizontal approach", seed=seed)
    ik = IKMixture.fit(P, Q, n_slices=16, n_centres=60, seed=seed)
    targets = Pt[:n_compare]
    t0 = time.perf_counter()
    Qm = np.array([ik.query(p) for p in targets])
    mix_s = (time.perf_counter() - t0) / len(targets)
    Qd, secs = drake_ik(targets)
    ok = np.all(np.isfinite(Qd), axis=1)
    pos_d = 1000.0 * np.linalg.norm(tcp_positions(Qd[ok]) - targets[ok], axis=1)
    pos_m = 1000.0 * np.linalg.norm(tcp_positions(Qm) - targets, axis=1)
    drake_ms = 1000.0 * float(np.mean(secs))
    rows.append(
        {
            "task": "ik_compare",
            "method": "ik_mixture vs drake InverseKinematics",
            "n_targets": int(len(targets)),
            "mixture_query_ms": 1000.0 * mix_s,
            "drake_ik_ms": drake_ms,
            "ratio_drake_over_mixture": drake_ms / (1000.0 * mix_s),
            "drake_success": int(ok.sum()),
            "mixture_mean_pos_err_mm": float(pos_m.mean()),
            "drake_mean_pos_err_mm": float(pos_d.mean()) if ok.any() else float("nan"),
        }
    )
    # Bad input: a goal outside the trained workspace must raise, not extrapolate.
    try:
        ik.query(np.array([1.4, 0.0, 0.4]))
        refused = False
    except ValueError:
        refused = True
    rows[-1]["outside_goal_refused"] = refused
    return rows


def reachable(p_tcp: np.ndarray) -> bool:
    """Whether the analytic IK has a solution for the approach pose at ``p_tcp``."""
    try:
        analytic_ik(p_tcp)
    except UnreachablePoseError:
        return False
    return True
