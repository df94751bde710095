"""Fixtures of the training tests: the tiny build's features from the stand-in backbone, a text encoder."""

import pytest

from rivervln.language.text_encoder import TextEncoder
from rivervln.perception.feature_cache import cache_features
from stand_in_backbones import MeanColourColumns as MeanColour


@pytest.fixture(scope="module")
def cached(tiny):
    cache_features(tiny, MeanColour(), progress=False)
    return tiny


@pytest.fixture(scope="module")
def text():
    return TextEncoder()
