"""What the refrigerator behaviour learns offline: the HME (§4.3) and the IK mixture (§4.4).

:func:`prepare` calibrates on the rendered dot sheet and trains the HME of RBF networks
(:mod:`.calibration`), trains the IK mixture on the RX90's analytic kinematics (:mod:`.ik`),
and saves both through :mod:`kiel_drake.store` (``hme.json``, ``ik_mixture.json``); with
``relearn=False`` it loads them when both files are there. The result, a
:class:`FridgeKnowledge`, is a plain picklable value: an evaluation ships it to its workers.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from kiel_drake import store
from kiel_drake.behaviors.fridge import calibration, ik
from kiel_drake.learning.hme import HMEReconstructor
from kiel_drake.learning.ik_mixture import IKMixture

__all__ = ["FridgeKnowledge", "prepare", "load_knowledge", "check_network_file", "HME_FILE",
           "IK_FILE"]

HME_FILE, IK_FILE = "hme.json", "ik_mixture.json"


@dataclass(frozen=True, kw_only=True)
class FridgeKnowledge:
    """The learned reconstruction (§4.3) and inverse kinematics (§4.4)."""

    hme: HMEReconstructor
    ik: IKMixture
    #: Where the files were read from or written to (for messages), "" if none.
    folder: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.hme, HMEReconstructor) or not self.hme.is_fitted:
            raise TypeError("hme must be a trained HMEReconstructor")
        if not isinstance(self.ik, IKMixture) or not self.ik.networks:
            raise TypeError("ik must be a trained IKMixture")


def load_knowledge(folder: str | Path) -> FridgeKnowledge:
    """Load both networks from ``folder``; ``store.StoreError`` names a missing or bad file."""
    folder = Path(folder)
    for name in (HME_FILE, IK_FILE):
        if not (folder / name).is_file():
            raise store.StoreError(f"{folder / name}: no such knowledge file")
    return FridgeKnowledge(hme=HMEReconstructor.load(folder / HME_FILE),
                           ik=IKMixture.load(folder / IK_FILE), folder=str(folder))


def prepare(folder: str | Path, *, seed: int = 0, relearn: bool = False,
            log: Callable[[str], None] = print, map_fn=None) -> FridgeKnowledge:
    """Load the knowledge from ``folder``, or learn it there (always with ``relearn``).

    ``map_fn`` (:mod:`kiel_drake.learning.parallel`, e.g. ``ray_map`` of an evaluation on
    Ray) fits the independent networks of the HME and of the IK mixture in parallel, as the
    report trained on its four processors (ch. 4); the result is the serial fit's."""
    folder = Path(folder)
    if not relearn and (folder / HME_FILE).is_file() and (folder / IK_FILE).is_file():
        knowledge = load_knowledge(folder)
        log(f"knowledge loaded from {folder}")
        return knowledge
    folder.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    sequence = calibration.record_calibration(seed=seed)
    hme = calibration.train_reconstructor(sequence, seed, map_fn=map_fn)
    hme.save(folder / HME_FILE)
    log(f"calibration: {len(sequence.images)} rendered images, "
        f"{sum(len(p.p1) for p in sequence.pairs)} associations, HME trained "
        f"({time.perf_counter() - t0:.1f} s)")
    t0 = time.perf_counter()
    mixture = ik.train_ik(seed=seed, map_fn=map_fn)
    mixture.save(folder / IK_FILE)
    log(f"IK mixture trained ({time.perf_counter() - t0:.1f} s)")
    # What is used is what was saved (a round trip through the store).
    return load_knowledge(folder)


def check_network_file(path: str | Path) -> None:
    """Load a file as either knowledge kind; ``store.StoreError`` if it is neither."""
    for cls in (HMEReconstructor, IKMixture):
        try:
            cls.load(path)
            return
        except store.StoreError:
            continue
    raise store.StoreError(f"{path}: neither an HME reconstructor nor an IK mixture file")
