"""Atlas bookkeeping: bleeding past panels and the masked copy."""

import numpy as np
import pytest

from services.pipeline.atlas import bleed, bleed_index, put


def test_bleeding_gives_every_texel_its_nearest_panel_texel_and_keeps_the_panels():
    panel = np.full((8, 8), -1, np.int16)
    panel[:, :3], panel[:, 5:] = 0, 1
    atlas = np.zeros((8, 8, 3), np.uint8)
    atlas[:, :3], atlas[:, 5:] = 10, 200
    out = bleed(atlas, bleed_index(panel))
    assert (out[:, :3] == 10).all() and (out[:, 5:] == 200).all()
    assert (out[:, 3] == 10).all() and (out[:, 4] == 200).all()


def test_put_copies_where_asked_in_place_into_views_and_refuses_mismatches():
    big = np.zeros((50, 60, 3), np.uint8)
    where = np.zeros((20, 25), bool)
    where[5:10, 3:8] = True
    put(big[10:30, 20:45], np.full((20, 25, 3), 7, np.uint8), where)
    assert (big[15:20, 23:28] == 7).all() and big.sum() == 7 * 25 * 3
    with pytest.raises(ValueError, match="float32"):
        put(np.zeros((4, 4), np.uint8), np.zeros((4, 4), np.float32), np.ones((4, 4), bool))
