import numpy as np
import pytest

from services.factory.synth import scenes
from services.factory.synth.generator import BACKGROUNDS, PRODUCT_BACKGROUNDS


def test_a_scene_is_a_reproducible_backdrop_with_objects_on_its_wall():
    a = scenes.scene(np.random.default_rng(3), 128)
    assert a.shape == (128, 128, 3) and a.dtype == np.uint8
    assert np.array_equal(a, scenes.scene(np.random.default_rng(3), 128))
    assert not np.array_equal(a, scenes.scene(np.random.default_rng(4), 128))
    # not a flat wall: the objects and the floor leave more than a few colours after blurring
    assert len(np.unique(a.reshape(-1, 3) // 16, axis=0)) > 3


@pytest.mark.parametrize("kind", scenes.OBJECTS)
def test_every_object_draws_inside_the_backdrop(kind):
    img = np.full((64, 64, 3), 128.0)
    for seed in range(20):
        scenes._draw(img, np.random.default_rng(seed), kind, 64)
    assert img.shape == (64, 64, 3) and (img != 128.0).any()


@pytest.mark.parametrize("kind", scenes.WALLS)
def test_every_wall_is_the_colour_asked_for_and_only_a_plain_one_is_flat(kind):
    colour = np.array([120.0, 90.0, 60.0])
    wall = scenes._wall(np.random.default_rng(1), kind, colour, 64)
    assert wall.shape == (64, 64, 3)
    assert np.allclose(wall.mean(axis=(0, 1)), colour, rtol=0.3)
    assert (wall.std(axis=(0, 1)) > 1).any() == (kind != "plain")


def test_an_unknown_wall_is_refused_by_name():
    with pytest.raises(ValueError, match="'marble'"):
        scenes._wall(np.random.default_rng(0), "marble", np.zeros(3), 8)


def test_an_unknown_object_is_refused_by_name():
    with pytest.raises(ValueError, match="'statue'"):
        scenes._draw(np.zeros((8, 8, 3)), np.random.default_rng(0), "statue", 8)


def test_the_backdrops_probabilities_sum_to_one():
    assert abs(sum(BACKGROUNDS.values()) - 1.0) < 1e-9 and BACKGROUNDS["scene"] > 0
    assert abs(sum(PRODUCT_BACKGROUNDS.values()) - 1.0) < 1e-9
    assert abs(sum(scenes.WALLS.values()) - 1.0) < 1e-9
