"""Fixtures for the tools/ tests."""
import pytest


@pytest.fixture(scope='session')
def toy_world(tmp_path_factory):
    """A toy world of 400 training and 60 validation images."""
    from lowlight_mm.datasets.toy import make_split
    root = tmp_path_factory.mktemp('toy_world')
    make_split(str(root), 'train', 400, seed=0, first_index=0)
    make_split(str(root), 'val', 60, seed=0, first_index=400)
    return root
