"""Arguments for writing small synthetic splits in tests."""

from argparse import Namespace


def dataset_args(
    out, split: str, count: int, mode: str = "model", seed: int = 3, width: int = 192, height: int = 256
) -> Namespace:
    """The command-line arguments of ``services.factory.synth.dataset`` for a small split."""
    return Namespace(
        out=str(out),
        count=count,
        seed=seed,
        split=split,
        garment="both",
        mode=mode,
        width=width,
        height=height,
        workers=1,
        texture_families="",
        lighting="",
        bodies="",
        progress=False,
    )
