"""Shared fixtures: a few real synthetic samples, rendered once per test session."""

import pytest

from services.factory.dataset import DatasetSplit, write_dataset
from tests.synthetic import dataset_args


@pytest.fixture(scope="session")
def photos(tmp_path_factory) -> DatasetSplit:
    """Four on-model photos at 384x512 with their ground truth."""
    root = tmp_path_factory.mktemp("photos")
    write_dataset(dataset_args(root, "test", 4, seed=5, width=384, height=512))
    return DatasetSplit(root, "test")
