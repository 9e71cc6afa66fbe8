"""Several balls in one frame (OverheadRenderer.render_balls, issue 26): each ball's disc holds
its own stripe colour, a nearer ball covers a farther one, one ball is `render` bit for bit."""

from dataclasses import replace
import math

from glory_common.rotations import quat_wxyz_to_matrix
from glory_sim.contact import centre_distances
from glory_sim.render import OverheadRenderer, RenderOptions, SceneBall
from glory_testing.arena_look import disc_mask, stripe_hues, stripe_shares
from glory_vision.arena_balls import hue_deg, hue_distance_deg, load_arena_balls
from glory_vision.ball import load_ball
from glory_vision.camera import load_camera
import numpy as np
import pytest

R = 0.29
CAM = load_camera()
ARENA = load_arena_balls()
BALL = load_ball()
# The noisiest options the renderer's users test with (test_vision_decoys: a ball is still
# found under them), and glossy shells under a strong vignette (test_vision_detect).
NOISY = RenderOptions(noise_std=8.0, blur_ksize=5, gain=0.4, seed=3)
GLOSSY = RenderOptions(specular=1.0, shininess=20, vignette=0.5, noise_std=3.0, seed=5)
LOOKS = {'default': RenderOptions(), 'noisy': NOISY, 'glossy': GLOSSY}
# Per look: (least own share, largest other share, largest mean-hue error deg) of a disc's
# stripe pixels (measured: 0.998 / 0.002 / 7.5 default, 0.897 / 0.068 / 18.9 noisy, 0.996 /
# 0.004 / 6.9 glossy; noise 8 on stripes dimmed to 0.4 of their colour moves a pixel's hue
# by about 8 deg, and the 5x5 blur mixes the stripes' edges with the shell).
BOUNDS = {'default': (0.98, 0.02, 10.0), 'noisy': (0.85, 0.1, 25.0), 'glossy': (0.98, 0.02, 10.0)}
# Flat one-colour balls (no shading, no shadow): a pixel's colour says which ball it shows.
FLAT = RenderOptions(ambient=1.0, diffuse=0.0, floor_contrast=0.0, shadow=0.0)
BLUE = replace(BALL, shell_bgr=(200, 80, 20), stripe_bgr=(200, 80, 20))
GREEN = replace(BALL, shell_bgr=(40, 170, 30), stripe_bgr=(40, 170, 30))
SPOTS = [(0.0, 0.0), (1.6, 2.4), (0.8, 1.2), (1.9, -0.2), (-0.2, 2.7), (0.3, 1.9)]


def random_rotation(rng):
    q = rng.normal(size=4)
    return quat_wxyz_to_matrix(q / np.linalg.norm(q))


def scene(rng, appearances):
    """Balls of ``appearances`` at distinct spots of SPOTS (over the whole image, corners
    included), each with a random orientation."""
    spots = rng.choice(len(SPOTS), len(appearances), replace=False)
    return [
        SceneBall((*SPOTS[s], R), random_rotation(rng), a)
        for s, a in zip(spots, appearances, strict=True)
    ]


def mean_hue(h):
    return float(np.degrees(np.angle(np.mean(np.exp(1j * np.radians(h))))) % 360.0)


@pytest.mark.parametrize('look', LOOKS)
def test_each_disc_holds_its_own_stripe_colour(look):
    three = list(ARENA.first(3).appearances)
    least_own, most_other, hue_err = BOUNDS[look]
    rend = OverheadRenderer(CAM, BALL, LOOKS[look])
    rng = np.random.default_rng(11)
    for _ in range(4):
        balls = scene(rng, three)
        img = rend.render_balls(balls)
        for k, b in enumerate(balls):
            hues = stripe_hues(img, disc_mask(CAM, b.center_map, R), b.ball.shell_bgr)
            assert hues.size > 300, (look, k)  # the stripes are seen (about 600..1300 px)
            share = stripe_shares(hues, three)
            assert share[k] > least_own, (look, k, share)
            assert np.delete(share, k).max() < most_other, (look, k, share)
            err = hue_distance_deg(mean_hue(hues), hue_deg(b.ball.stripe_bgr))
            assert err < hue_err, (look, k, err)


@pytest.mark.parametrize('look', LOOKS)
def test_four_appearances_told_apart_by_their_mean_stripe_hue(look):
    """Robot 4 (magenta) is the closest to robot 1 (red) once the red stripes' edges are
    blended with the blue shell (they are purple): per pixel up to a quarter of a red ball's
    stripe pixels are nearer magenta, but the disc's mean stripe hue is its own robot's."""
    four = list(ARENA.appearances)
    ref = np.array([float(hue_deg(a.stripe_bgr)) for a in four])
    rend = OverheadRenderer(CAM, BALL, LOOKS[look])
    rng = np.random.default_rng(12)
    for _ in range(3):
        balls = scene(rng, four)
        img = rend.render_balls(balls)
        for k, b in enumerate(balls):
            hues = stripe_hues(img, disc_mask(CAM, b.center_map, R), b.ball.shell_bgr)
            d = hue_distance_deg(mean_hue(hues), ref)
            assert np.argmin(d) == k and np.delete(d, k).min() - d[k] > 15, (look, k, d)


@pytest.mark.parametrize('look', ['default', 'noisy'])
def test_one_ball_is_render_bit_for_bit_and_noise_advances_once_per_frame(look):
    opt = replace(LOOKS[look], light_dir=(0.3, -0.2, 1.0))
    one, many = OverheadRenderer(CAM, BALL, opt), OverheadRenderer(CAM, BALL, opt)
    rng = np.random.default_rng(3)
    for c in [(0.8, 1.2, R), (1.9, 2.6, R), (-0.3, -0.5, R)]:
        rot = random_rotation(rng)
        a = one.render(c, rot)
        b = many.render_balls([SceneBall(c, rot, BALL)])
        np.testing.assert_array_equal(a, b)
    # three balls are one frame: the next frame's noise is the same in both renderers
    many.render_balls(scene(rng, list(ARENA.first(3).appearances)))
    one.render((0.8, 1.2, R), np.eye(3))
    assert many.frame_index == one.frame_index == 4
    np.testing.assert_array_equal(
        one.render((0.5, 0.5, R), np.eye(3)),
        many.render_balls([SceneBall((0.5, 0.5, R), np.eye(3), BALL)]),
    )


@pytest.mark.parametrize(
    'near, far',
    [
        # two balls on the floor 2R + 2 cm apart far out along the image's long side: from the
        # camera the inner one hides a crescent of the outer one
        ((0.8, 2.65, R), (0.8, 2.65 + 2 * R + 0.02, R)),
        # a ball lifted above another (a valid input, not a physical one)
        ((0.5, 1.0, 1.2), (0.6, 1.1, R)),
    ],
)
def test_the_nearer_ball_covers_the_farther_one(near, far):
    rend = OverheadRenderer(CAM, BLUE, FLAT)
    both = disc_mask(CAM, near, R, 1.5) & disc_mask(CAM, far, R, 1.5)
    assert both.sum() > 100  # their images do overlap
    pair = [SceneBall(near, np.eye(3), BLUE), SceneBall(far, np.eye(3), GREEN)]
    for order in (pair, pair[::-1]):
        img = rend.render_balls(order).astype(int)
        assert np.abs(img[both] - BLUE.shell_bgr).max() <= 1  # the near (blue) one
        only_far = disc_mask(CAM, far, R, 1.5) & ~disc_mask(CAM, near, R, -1.5)
        assert only_far.sum() > 100
        assert np.abs(img[only_far] - GREEN.shell_bgr).max() <= 1


def test_a_ball_outside_the_image_is_fine():
    rend = OverheadRenderer(CAM, BALL, RenderOptions())
    inside = SceneBall((0.8, 1.2, R), np.eye(3), ARENA.appearance('robot1'))
    away = SceneBall((12.0, -9.0, R), np.eye(3), ARENA.appearance('robot2'))
    behind = SceneBall((0.8, 1.2, 4.0), np.eye(3), ARENA.appearance('robot3'))
    alone = rend.render_balls([inside])
    np.testing.assert_array_equal(rend.render_balls([away, inside, behind]), alone)
    edge = SceneBall((0.8, 3.75, R), np.eye(3), ARENA.appearance('robot2'))  # half out
    img = rend.render_balls([inside, edge])
    changed = np.abs(img.astype(int) - alone).sum(axis=2) > 30
    assert 500 < changed[:, 700:].sum() and not changed[:, :400].any()
    np.testing.assert_array_equal(rend.render_balls([]), rend.floor)  # an empty arena


def test_balls_in_contact_still_render():
    """Closer than 2R (touching, even overlapping shells) is contact.py's to report; the
    renderer draws both."""
    rend = OverheadRenderer(CAM, BLUE, FLAT)
    a, b = (0.8, 1.0, R), (0.8, 1.0 + 1.5 * R, R)
    assert centre_distances(np.array([a, b]))[0, 1] < 2 * R
    img = rend.render_balls([SceneBall(a, np.eye(3), BLUE), SceneBall(b, np.eye(3), GREEN)])
    for c, look in ((a, BLUE), (b, GREEN)):
        own = disc_mask(CAM, c, R, 1.5)
        hits = (np.abs(img[own].astype(int) - look.shell_bgr).max(axis=1) <= 1).sum()
        assert hits > 0.3 * own.sum()


def test_overlapping_shadows_make_one_shadow():
    """Under a low side light the shadows of two neighbours overlap; where they do the floor
    is as dark as under one shadow, not darker."""
    opt = RenderOptions(light_dir=(0.0, 1.0, 0.6), shadow=1.0, shadow_softness=0.02)
    rend = OverheadRenderer(CAM, BALL, opt)
    a, b = (0.8, 0.6, R), (0.8, 0.6 + 2 * R + 0.05, R)
    two = rend.render_balls([SceneBall(a, np.eye(3), BALL), SceneBall(b, np.eye(3), BALL)])
    one = rend.render(a, np.eye(3))
    floor = ~(disc_mask(CAM, a, R, -3) | disc_mask(CAM, b, R, -3))
    dark_one = (one.astype(int).sum(axis=2)[floor]).min()
    dark_two = (two.astype(int).sum(axis=2)[floor]).min()
    assert abs(dark_two - dark_one) <= 3
    # a's shadow stays where b's box was drawn over it (not relit by b's)
    in_a = floor & ((one.astype(int) - rend.floor).sum(axis=2) < -60)
    assert in_a.sum() > 3000
    assert ((two.astype(int) - one).sum(axis=2)[in_a]).max() <= 3
    # and the second shadow is really there (b's falls towards a, over a's: measured 1553
    # floor pixels darker than in a's frame alone)
    assert ((two.astype(int) - one).sum(axis=2)[floor] < -60).sum() > 1000


def test_bad_balls_are_refused_and_nothing_advances():
    rend = OverheadRenderer(CAM, BALL, RenderOptions(noise_std=2.0))
    good = SceneBall((0.8, 1.2, R), np.eye(3), BALL)
    for bad, text in [
        (SceneBall((0.8, math.nan, R), np.eye(3), BALL), 'render_balls: ball 1: non-finite'),
        (SceneBall((0.8, 1.2, R), np.full((3, 3), np.inf), BALL), 'ball 1: non-finite'),
        (SceneBall((0.8, 1.2, R), 2 * np.eye(3), BALL), 'ball 1: rotation (body -> map) is not'),
        (((0.8, 1.2, R), np.eye(3)), 'ball 1: expected a SceneBall'),
        (SceneBall((0.8, 1.2, R), np.eye(3), 'red'), 'ball 1: expected a SceneBall'),
    ]:
        with pytest.raises(ValueError) as exc:
            rend.render_balls([good, bad])
        assert text in str(exc.value) and '\n' not in str(exc.value)
    assert rend.frame_index == 0
    with pytest.raises(ValueError, match='render: non-finite pose'):  # render as before
        rend.render((math.inf, 0.0, R), np.eye(3))
