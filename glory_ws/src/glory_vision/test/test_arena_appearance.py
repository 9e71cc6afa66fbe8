"""The arena tracker's appearance verdict and assignment, on synthetic discs (no renderer)."""

import cv2
from glory_vision.arena_appearance import AppearanceVerdict, disc_appearance
from glory_vision.arena_balls import hue_deg, load_arena_balls
from glory_vision.arena_tracker import ArenaTrackerOptions, _assign
import numpy as np
import pytest

ARENA = load_arena_balls().first(3)
HUES = np.array([float(hue_deg(a.stripe_bgr)) for a in ARENA.appearances])
SHELL = ARENA.appearances[0].shell_bgr
SHELL_HUE = float(hue_deg(SHELL))
OPT = ArenaTrackerOptions()
CIRCLE = np.column_stack(
    [
        100 + 50 * np.cos(np.linspace(0, 2 * np.pi, 48)),
        100 + 50 * np.sin(np.linspace(0, 2 * np.pi, 48)),
    ]
)


def disc(stripe_bgr, width=7, noise=0.0, seed=0, highlight=False):
    """A grey image with a shell-blue disc (radius 50 px at (100, 100)) crossed by a '+' of
    stripes ``width`` px wide, blurred edges, optional noise and a clipped highlight."""
    img = np.full((200, 200, 3), 120, np.uint8)
    cv2.circle(img, (100, 100), 50, SHELL, -1)
    if stripe_bgr is not None:
        m = np.zeros((200, 200), np.uint8)
        cv2.line(m, (50, 100), (150, 100), 255, width)
        cv2.line(m, (100, 50), (100, 150), 255, width)
        inside = np.zeros_like(m)
        cv2.circle(inside, (100, 100), 50, 255, -1)
        img[(m > 0) & (inside > 0)] = stripe_bgr
    img = cv2.GaussianBlur(img, (3, 3), 0)
    if highlight:  # a clipped white spot on a stripe: its hue must not count
        cv2.circle(img, (100, 100), 6, (255, 255, 255), -1)
    if noise:
        n = np.random.default_rng(seed).normal(0, noise, img.shape)
        img = np.clip(img + n, 0, 255).astype(np.uint8)
    return img


@pytest.mark.parametrize('k', [0, 1, 2])
def test_each_robots_stripes_identify_it(k):
    a = disc_appearance(disc(ARENA.appearances[k].stripe_bgr), CIRCLE, HUES, SHELL_HUE, OPT)
    assert a.verdict == AppearanceVerdict.IDENTIFIED and a.robot == k and a.candidates == (k,)
    assert abs((a.hue_deg - HUES[k] + 180) % 360 - 180) < 5  # the stripes' edges do not pull
    assert a.stripe_pixels > 300


def test_noise_and_a_clipped_highlight_do_not_change_the_verdict():
    for k in range(3):
        img = disc(ARENA.appearances[k].stripe_bgr, noise=8.0, seed=k, highlight=True)
        a = disc_appearance(img, CIRCLE, HUES, SHELL_HUE, OPT)
        assert a.verdict == AppearanceVerdict.IDENTIFIED and a.robot == k, (k, a)


def test_a_hue_between_two_robots_is_ambiguous_with_both_as_candidates():
    a = disc_appearance(disc((20, 110, 220)), CIRCLE, HUES, SHELL_HUE, OPT)  # orange, 27 deg
    assert a.verdict == AppearanceVerdict.AMBIGUOUS and a.robot is None
    assert a.candidates == (0, 1)


def test_too_few_stripe_pixels_leave_every_robot_a_candidate():
    img = disc(None)
    img[98:102, 98:102] = ARENA.appearances[1].stripe_bgr  # a speck of a stripe: 16 px
    a = disc_appearance(img, CIRCLE, HUES, SHELL_HUE, OPT)
    assert a.verdict == AppearanceVerdict.AMBIGUOUS and a.candidates == (0, 1, 2)
    assert 0 < a.stripe_pixels < OPT.min_stripe_pixels


def test_hairline_stripes_blended_with_the_shell_never_name_another_robot():
    """1 px yellow stripes, blurred: every pixel is a blend with the blue shell (its hue moves
    towards green); the verdict keeps yellow among the candidates, never names green."""
    a = disc_appearance(
        disc(ARENA.appearances[1].stripe_bgr, width=1), CIRCLE, HUES, SHELL_HUE, OPT
    )
    assert a.verdict in (AppearanceVerdict.IDENTIFIED, AppearanceVerdict.AMBIGUOUS)
    assert 1 in a.candidates and a.robot in (1, None)


def test_no_stripes_is_stripeless_and_a_foreign_hue_is_foreign():
    assert (
        disc_appearance(disc(None), CIRCLE, HUES, SHELL_HUE, OPT).verdict
        == AppearanceVerdict.STRIPELESS
    )
    magenta = load_arena_balls().appearance('robot4').stripe_bgr
    a = disc_appearance(disc(magenta), CIRCLE, HUES, SHELL_HUE, OPT)
    assert a.verdict == AppearanceVerdict.FOREIGN and a.candidates == ()


def test_a_disc_out_of_the_frame_or_degenerate_is_stripeless():
    img = disc(ARENA.appearances[0].stripe_bgr)
    far = CIRCLE + 1000.0
    assert disc_appearance(img, far, HUES, SHELL_HUE, OPT).verdict == AppearanceVerdict.STRIPELESS
    nan = np.full((48, 2), np.nan)
    assert disc_appearance(img, nan, HUES, SHELL_HUE, OPT).stripe_pixels == 0


def test_assignment_serves_most_robots_then_least_cost_one_detection_each():
    # robot 0 could take 0 (cost 1) or 1 (cost 5); robot 1 only 0 (cost 2): both served
    pairs = {0: [(0, 1.0, 'appearance'), (1, 5.0, 'appearance')], 1: [(0, 2.0, 'motion')]}
    assert _assign(2, pairs) == {0: (1, 'appearance'), 1: (0, 'motion')}
    # two robots, one detection: the cheaper robot gets it, never both
    pairs = {0: [(0, 3.0, 'motion')], 1: [(0, 1.0, 'motion')], 2: []}
    assert _assign(3, pairs) == {1: (0, 'motion')}
    assert _assign(2, {0: [], 1: []}) == {}


def test_options_are_validated():
    with pytest.raises(ValueError, match='max_hue_error_deg'):
        ArenaTrackerOptions(max_hue_error_deg=200.0)
    with pytest.raises(ValueError, match='min_stripe_pixels'):
        ArenaTrackerOptions(min_stripe_pixels=0)
