"""Arguments for writing small synthetic splits in tests."""

from argparse import Namespace

from services.factory.synth.dataset import dataset_options


def dataset_args(
    out, split: str, count: int, mode: str = "model", seed: int = 3, width: int = 192, height: int = 256
) -> Namespace:
    """The command-line arguments of ``services.factory.synth.dataset`` for a small split."""
    return dataset_options(out, count=count, seed=seed, split=split, mode=mode, width=width, height=height, workers=1)
