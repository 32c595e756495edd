"""Fixtures of the mapping tests."""

from __future__ import annotations

import numpy as np
import pytest
from mapping_helpers import K_SMALL


@pytest.fixture(scope="session")
def K() -> np.ndarray:
    return K_SMALL.copy()
