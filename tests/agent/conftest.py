import pytest
from agent_helpers import SMALL_CAMERA

from fasteqa.config import CameraConfig, FastEQAConfig


@pytest.fixture(scope="session")
def small_config() -> FastEQAConfig:
    """FAST-EQA with a small camera so that episodes run in a second or two."""
    return FastEQAConfig().with_overrides(SMALL_CAMERA)


@pytest.fixture(scope="session")
def small_camera() -> CameraConfig:
    return CameraConfig(width=160, height=120)
