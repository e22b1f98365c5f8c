"""FaultSpec, its command-line form, the pure fault functions and frame_is_plausible."""

from __future__ import annotations

import numpy as np
import pytest

from kiel_drake.vision.faults import (
    FaultSpec,
    FrameFaults,
    apply_faults,
    frame_faults,
    parse_faults,
)
from kiel_drake.vision.plausibility import FrameCheck, frame_is_plausible


def scene(seed=0, noise=3.0):
    """A table with three objects and sensor noise, like the overhead camera's image."""
    rng = np.random.default_rng(seed)
    image = np.full((120, 160), 93.0)
    image[20:50, 30:70] = 230
    image[70:100, 90:110] = 40
    image[30:45, 120:150] = 160
    image += rng.normal(0, noise, image.shape)
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


# --------------------------------------------------------------------------- FaultSpec
def test_cli_form_parses_and_round_trips():
    spec = parse_faults("drop=0.05,freeze=0.02,saltpepper=0.03,brightness=-0.25,noise=8")
    assert spec == FaultSpec(drop=0.05, freeze=0.02, saltpepper=0.03, brightness=-0.25,
                             noise=8.0)
    assert parse_faults(str(spec)) == spec
    assert parse_faults(" burst = 0.1 , burst_frames=4, burst_noise=30 ") == FaultSpec(
        burst=0.1, burst_frames=4, burst_noise=30.0)
    assert parse_faults("") == parse_faults("none") == FaultSpec()
    assert str(FaultSpec()) == "none" and not FaultSpec().active and spec.active


BAD_CLI = [
    ("dorp=0.05", r"^faults: unknown key 'dorp' \(known: drop, freeze"),
    ("drop=abc", r"^faults: drop=abc: not a number$"),
    ("drop=1.5", r"^faults: drop=1.5: drop must lie in \[0, 1\], got 1.5$"),
    ("drop=-0.1", r"^faults: drop=-0.1: drop must lie in \[0, 1\]"),
    ("freeze=nan", r"^faults: freeze=nan: freeze must be finite"),
    ("noise=inf", r"^faults: noise=inf: noise must be finite"),
    ("noise=-8", r"^faults: noise=-8: noise must lie in \[0, 255\]"),
    ("noise=300", r"^faults: noise=300: noise must lie in \[0, 255\]"),
    ("brightness=-1.5", r"^faults: brightness=-1.5: brightness must lie in \[-1, ∞\)"),
    ("saltpepper=2", r"^faults: saltpepper=2: saltpepper must lie in \[0, 1\]"),
    ("burst_frames=2.5", r"^faults: burst_frames=2.5: must be a whole number"),
    ("burst_frames=0", r"^faults: burst_frames=0: burst_frames must be >= 1"),
    ("burst=0.1,burst_noise=-3", r"^faults: burst_noise=-3: burst_noise must lie"),
    ("drop", r"^faults: 'drop' needs a value"),
    ("drop=", r"^faults: 'drop=' needs a value"),
    ("drop=0.1,,noise=2", r"^faults: empty item"),
    ("drop=0.1,drop=0.2", r"^faults: 'drop' given twice$"),
]


@pytest.mark.parametrize("text, match", BAD_CLI, ids=[b[0] for b in BAD_CLI])
def test_bad_cli_form_is_one_line_naming_key_and_value(text, match):
    with pytest.raises(ValueError, match=match) as info:
        parse_faults(text)
    assert "\n" not in str(info.value)


def test_spec_is_keyword_only_typed_and_validated():
    with pytest.raises(TypeError):
        FaultSpec(0.1)  # keyword-only
    with pytest.raises(TypeError, match="drop must be a number"):
        FaultSpec(drop="0.1")
    with pytest.raises(TypeError, match="noise must be a number"):
        FaultSpec(noise=True)
    with pytest.raises(TypeError, match="burst_frames must be an int"):
        FaultSpec(burst_frames=2.0)
    with pytest.raises(ValueError, match="freeze must lie in"):
        FaultSpec(freeze=1.01)
    with pytest.raises(TypeError):
        parse_faults(None)
    with pytest.raises(AttributeError):
        FaultSpec().drop = 0.5  # frozen


# --------------------------------------------------------------------------- pure functions
def test_fault_decisions_are_a_pure_function_of_seed_and_frame():
    spec = FaultSpec(drop=0.3, freeze=0.3, burst=0.2)
    a = [frame_faults(spec, 7, k) for k in range(50)]
    assert a == [frame_faults(spec, 7, k) for k in range(50)]
    assert a != [frame_faults(spec, 8, k) for k in range(50)]
    assert not frame_faults(FaultSpec(freeze=1.0), 0, 3, can_freeze=False).frozen
    carried = frame_faults(FaultSpec(), 0, 3, burst_left=2)
    assert carried.burst and carried.burst_left == 1
    with pytest.raises(ValueError, match="seed"):
        frame_faults(spec, -1, 0)


def test_apply_faults_leaves_the_input_alone_and_is_repeatable():
    image = scene()
    before = image.copy()
    spec = FaultSpec(noise=8, saltpepper=0.03, brightness=-0.25)
    info = frame_faults(spec, 1, 4)
    out = apply_faults(image, spec, 1, info)
    assert np.array_equal(image, before) and out is not image
    assert np.array_equal(out, apply_faults(image, spec, 1, info))
    assert np.array_equal(apply_faults(image, spec, 1, FrameFaults(4, dropped=True)),
                          np.zeros_like(image))
    with pytest.raises(ValueError, match="previous frame"):
        apply_faults(image, spec, 1, FrameFaults(4, frozen=True), previous=None)
    with pytest.raises(ValueError, match="uint8 grey"):
        apply_faults(image.astype(float), spec, 1, info)


# --------------------------------------------------------------------------- plausibility
def test_good_frames_are_plausible():
    first, second = scene(0), scene(1)
    assert frame_is_plausible(first)
    check = frame_is_plausible(second, first)
    assert check and check.reason == "" and abs(check.gain - 1.0) < 0.02


def test_each_implausible_frame_is_flagged_with_its_reason():
    good = scene(0)
    nxt = scene(1)
    black = np.zeros_like(good)
    cases = {
        "dropped (all black)": (black, good, "blank"),
        "black with impulse noise": (apply_faults(black, FaultSpec(saltpepper=0.03), 0,
                                                  FrameFaults(1)), good, "blank"),
        "uniform grey": (np.full_like(good, 128), good, "blank"),
        "frozen": (good.copy(), good, "frozen"),
        "darker by 25 %": (apply_faults(nxt, FaultSpec(brightness=-0.25), 0, FrameFaults(1)),
                           good, "brightness jump"),
        "brighter by 30 %": (apply_faults(nxt, FaultSpec(brightness=0.3), 0, FrameFaults(1)),
                             good, "brightness jump"),
        "other size": (good[:100], good, "size changed"),
    }
    for what, (image, previous, reason) in cases.items():
        check = frame_is_plausible(image, previous)
        assert isinstance(check, FrameCheck)
        assert not check and check.reason.startswith(reason), (what, check)
    dark = frame_is_plausible(cases["darker by 25 %"][0], good)
    assert dark.gain == pytest.approx(0.75, abs=0.02)


def test_what_must_not_be_flagged():
    good = scene(0)
    nxt = scene(1)
    # the arm entering a third of the view changes the mean a lot, not the global gain
    arm = nxt.copy()
    arm[:, :55] = 15
    assert frame_is_plausible(arm, good)
    # 3 % salt-and-pepper and sigma = 8 noise are not jumps
    noisy = apply_faults(nxt, FaultSpec(saltpepper=0.03, noise=8), 0, FrameFaults(1))
    assert frame_is_plausible(noisy, good)
    # a constant brightness offset: the darkened frames agree with each other
    dim = FaultSpec(brightness=-0.25)
    a = apply_faults(good, dim, 0, FrameFaults(1))
    b = apply_faults(nxt, dim, 0, FrameFaults(2))
    assert frame_is_plausible(a) and frame_is_plausible(b, a)
    # a noise-free still scene: identical frames are legitimate when asked not to check
    assert frame_is_plausible(good, good.copy(), check_frozen=False)
    # a previous frame too dark to compare with gives no gain verdict
    assert frame_is_plausible(good, np.full_like(good, 5), check_frozen=False)


def test_plausibility_argument_errors():
    good = scene(0)
    with pytest.raises(ValueError, match="uint8 grey"):
        frame_is_plausible(good.astype(float))
    with pytest.raises(ValueError, match="previous must be"):
        frame_is_plausible(good, np.dstack([good] * 3))
    with pytest.raises(TypeError, match="numpy"):
        frame_is_plausible(good.tolist())
    with pytest.raises(ValueError, match="at least 3"):
        frame_is_plausible(np.zeros((2, 2), np.uint8))
    with pytest.raises(ValueError, match="max_gain_change"):
        frame_is_plausible(good, good, max_gain_change=float("nan"))
    with pytest.raises(ValueError, match="step"):
        frame_is_plausible(good, good, step=0)
    with pytest.raises(ValueError, match="limit"):
        frame_is_plausible(np.zeros((4097, 4096), np.uint8))
