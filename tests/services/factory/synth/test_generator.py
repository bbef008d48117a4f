import numpy as np

from services.factory.synth.generator import Config, Generator


def test_a_sample_does_not_depend_on_the_samples_before_it():
    config = Config(width=128, height=160)
    warm = Generator(config)
    for i in range(2):
        warm.sample(5, i)
    a = warm.sample(5, 2)
    b = Generator(config).sample(5, 2)
    assert np.array_equal(a.image, b.image)
    assert np.array_equal(a.uv, b.uv)
    assert a.record == b.record
