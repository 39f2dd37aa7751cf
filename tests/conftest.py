"""Shared fixtures."""

from __future__ import annotations

import pytest

from builders import random_local_motion
from motionsphere import totalcapture_skeleton


@pytest.fixture
def skeleton():
    return totalcapture_skeleton()


@pytest.fixture
def noisy_motion():
    return random_local_motion(2000, seed=7)
