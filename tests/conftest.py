"""Fixtures shared by the test modules: the paper's camera and crops."""

import pytest

from rowlib import Camera, Crop


@pytest.fixture(scope="module")
def cam():
    return Camera.paper()


@pytest.fixture(scope="module")
def soy():
    return Crop.soybean()


@pytest.fixture(scope="module")
def ideal():
    return Camera.paper(distorted=False)
