import pytest

from rivervln.data import build_dataset


@pytest.fixture(scope="session")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("tiny")
    build_dataset(root, "tiny", seed=0, workers=1, progress=False)
    return root
