import numpy as np
import pytest

from services.factory.synth.textures import FAMILIES, render_texture, sample_spec
from services.pipeline.template import load_template


@pytest.fixture(scope="module")
def texels():
    t = load_template("tshirt")
    return t.texel_pattern(256)


@pytest.mark.parametrize("family", FAMILIES)
def test_every_family_renders_deterministically(texels, family):
    x, y, panel = texels
    spec = sample_spec(np.random.default_rng(4), (family,), residue=2)
    assert spec.family == family and spec.seed % 4 == 2
    a = render_texture(spec, x, y, panel, 0, (0.0, 1.25))
    b = render_texture(spec, x, y, panel, 0, (0.0, 1.25))
    assert a.shape == (256, 256, 3) and a.dtype == np.uint8
    assert np.array_equal(a, b)
    if family not in ("solid",):
        assert a[panel >= 0].std() > 1.0  # a print, not a flat colour


def test_prints_are_laid_out_in_metres_across_panels(texels):
    x, y, panel = texels
    spec = sample_spec(np.random.default_rng(0), ("stripes",))
    spec.params.update(angle=0.0, width=0.02, duty=0.5)
    tex = render_texture(spec, x, y, panel, 0, (0.0, 1.25))
    # vertical stripes 2 cm wide: texels 1 cm apart in x on any panel differ in colour
    for p in np.unique(panel[panel >= 0]):
        sel = panel == p
        on = (x[sel] / 0.02) % 1.0 < 0.5
        colors = tex[sel]
        assert np.allclose(colors[on].std(axis=0), 0) and np.allclose(colors[~on].std(axis=0), 0)
