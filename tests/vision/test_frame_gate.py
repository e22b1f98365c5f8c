"""The frame gate of the closed loops (issue 18): impulse noise, noise level, gate_frame."""

from __future__ import annotations

import numpy as np
import pytest

from kiel_drake.vision.faults import FaultSpec, apply_faults, frame_faults
from kiel_drake.vision.plausibility import (
    FrameGate,
    gate_frame,
    noise_level,
    remove_impulse_noise,
)


def scene(seed=0, noise=3.0, shift=0):
    """A table with objects and sensor noise; ``shift`` moves one object (a moving arm)."""
    rng = np.random.default_rng(seed)
    image = np.full((120, 160), 93.0)
    image[20:50, 30 + shift:70 + shift] = 230
    image[70:100, 90:110] = 40
    image += rng.normal(0, noise, image.shape)
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


def feed(frames, **options):
    gate, verdicts = FrameGate(), []
    for frame in frames:
        verdict = gate_frame(gate, frame, **options)
        gate = verdict.gate
        verdicts.append(verdict)
    return verdicts


def test_noise_level_reads_the_sensor_noise_not_the_edges():
    assert noise_level(scene(noise=0.0)) == pytest.approx(0.0, abs=0.05)
    for sigma in (3.0, 8.0, 25.0):
        assert noise_level(scene(1, noise=sigma)) == pytest.approx(sigma, rel=0.12)


def test_impulse_noise_is_removed_only_when_present():
    clean = scene(2)
    same, fraction = remove_impulse_noise(clean)
    assert same is clean and fraction < 0.002  # a clean frame is used untouched
    spec = FaultSpec(saltpepper=0.03)
    noisy = apply_faults(clean, spec, 5, frame_faults(spec, 5, 0))
    before = np.abs(noisy.astype(int) - clean).mean()
    repaired, fraction = remove_impulse_noise(noisy)
    after = np.abs(repaired.astype(int) - clean).mean()
    assert 0.015 < fraction < 0.035
    assert before > 3.0 and after < 0.2 * before
    # pixels that are not impulses keep their value
    untouched = (noisy != 0) & (noisy != 255)
    assert np.array_equal(repaired[untouched], noisy[untouched])


def test_a_good_sequence_passes_after_the_first_frame():
    verdicts = feed([scene(k, shift=k) for k in range(5)])
    assert not verdicts[0] and verdicts[0].reason.startswith("first frame")
    assert all(verdicts[1:]) and verdicts[-1].gate.accepted == 4


@pytest.mark.parametrize("fault, reason", [
    ("black", "blank"),
    ("frozen", "frozen"),
    ("darker", "brightness jump"),
    ("burst", "noise burst"),
])
def test_implausible_frames_are_refused_and_the_next_good_one_accepted(fault, reason):
    frames = [scene(0), scene(1)]
    if fault == "black":
        frames.append(np.zeros_like(frames[0]))
    elif fault == "frozen":
        frames.append(frames[-1].copy())
    elif fault == "darker":
        frames.append((scene(2).astype(float) * 0.7).astype(np.uint8))
    else:
        frames.append(scene(2, noise=25.0))
    frames.append(scene(3))
    verdicts = feed(frames)
    assert verdicts[1] and not verdicts[2] and verdicts[3]
    assert verdicts[2].reason.startswith(reason), verdicts[2].reason


def test_constant_faults_are_no_jump():
    """Every frame 25 % darker, or every frame noisy, from the start: accepted."""
    for spec in (FaultSpec(brightness=-0.25), FaultSpec(noise=8.0),
                 FaultSpec(saltpepper=0.03)):
        frames = [apply_faults(scene(k), spec, 1, frame_faults(spec, 1, k)) for k in range(4)]
        assert all(feed(frames)[1:]), spec


def test_a_lasting_change_becomes_the_new_normal():
    """The light really changed: after `reanchor` agreeing frames it is accepted."""
    frames = [scene(0), scene(1)] + [(scene(k).astype(float) * 0.6).astype(np.uint8)
                                     for k in range(2, 12)]
    accepted = [bool(v) for v in feed(frames, reanchor=4)]
    # the first darker frame, then `reanchor` agreeing ones refused, then accepted
    assert accepted[1] and accepted.index(True, 2) == 2 + 4 and all(accepted[6:])


def test_a_still_scene_without_sensor_noise_is_not_refused_for_ever():
    still = scene(0, noise=0.0)
    accepted = [bool(v) for v in feed([still.copy() for _ in range(6)], max_frozen=2)]
    # the reference, two refused repeats, then accepted while the scene stays still
    assert accepted == [False, False, False, True, True, True]
    moved = [still.copy() for _ in range(5)] + [scene(1, noise=0.0, shift=3), still.copy()]
    accepted = [bool(v) for v in feed(moved, max_frozen=2)]
    assert accepted == [False, False, False, True, True, True, True]
    assert all(feed([still.copy() for _ in range(3)], check_frozen=False)[1:])


def test_gate_argument_errors():
    with pytest.raises(TypeError, match="FrameGate"):
        gate_frame({}, scene())
    with pytest.raises(ValueError, match="reanchor"):
        gate_frame(FrameGate(), scene(), reanchor=0)
    with pytest.raises(ValueError, match="max_frozen"):
        gate_frame(FrameGate(), scene(), max_frozen=-1)
    with pytest.raises(ValueError, match="uint8"):
        gate_frame(FrameGate(), scene().astype(float))


# --------------------------------------------------------------------------- a moving camera
def test_two_frames_at_rest_agree_through_constant_faults_not_through_a_glitch():
    from kiel_drake.vision.faults import FrameFaults
    from kiel_drake.vision.plausibility import still_frames_agree

    first, second = scene(1), scene(2)  # the same view, other sensor noise
    assert still_frames_agree(first, second)
    # constant conditions of every frame pass: salt and pepper, noise, a darker camera
    for spec in (FaultSpec(saltpepper=0.03), FaultSpec(noise=8.0), FaultSpec(brightness=-0.25)):
        a = apply_faults(first, spec, 0, frame_faults(spec, 0, 1))
        b = apply_faults(second, spec, 0, frame_faults(spec, 0, 2))
        assert still_frames_agree(a, b), spec
    # a dropped frame, a frozen one, the view of another pose, a burst, a brightness jump
    black = apply_faults(second, FaultSpec(drop=1.0), 0, FrameFaults(frame=0, dropped=True))
    assert "blank" in still_frames_agree(first, black).reason
    assert "frozen" in still_frames_agree(first, first.copy()).reason
    assert still_frames_agree(first, first.copy(), check_frozen=False)
    assert "changed" in still_frames_agree(scene(1, shift=12), second).reason
    noisy = scene(2, noise=25.0)
    assert "noise jump" in still_frames_agree(first, noisy).reason
    darker = np.clip(second * 0.75, 0, 255).astype(np.uint8)
    assert "changed" in still_frames_agree(first, darker).reason
    with pytest.raises(ValueError, match="second"):
        still_frames_agree(first, np.zeros((2, 2), np.uint8))
