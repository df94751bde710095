import json
import os

import pytest
from hypothesis import settings

# CI runs the same examples every time (reproducible); local runs explore new ones.
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("dev", deadline=None, print_blob=True)
settings.load_profile("ci" if os.environ.get("CI") else "dev")


DESIGN_EXAMPLE = {  # docs/architecture.md, Contracts, verbatim
    "instruction": "Pass through the left opening of the bridge, then stop beside the red building.",
    "phases": [
        {"phase": "search", "target": "bridge_opening", "attributes": {"side": "left"}},
        {"phase": "approach", "target": "bridge_opening", "attributes": {"side": "left"}},
        {"phase": "pass", "target": "bridge_opening", "attributes": {"side": "left"}},
        {"phase": "search", "target": "building", "attributes": {"color": "red"}},
        {"phase": "approach", "target": "building", "attributes": {"color": "red"}},
        {"phase": "stop-near-target", "target": "building", "attributes": {"color": "red"}}]}


@pytest.fixture()
def design_example():
    return json.loads(json.dumps(DESIGN_EXAMPLE))


@pytest.fixture(scope="session")
def tiny(tmp_path_factory):
    """A tiny dataset (5 routes), built once per test session."""
    from rivervln.data import build_dataset

    root = tmp_path_factory.mktemp("tiny")
    build_dataset(root, "tiny", seed=0, workers=1, progress=False)
    return root
