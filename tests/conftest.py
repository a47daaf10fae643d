import os
from pathlib import Path

import pytest

os.environ.setdefault("PCHANDS_DEVICE", "cpu")

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="session")
def data_dir():
    return DATA


def cuda_available():
    import warp as wp

    from pchands_warp.core.device import init_warp

    init_warp()
    return wp.is_cuda_available()
