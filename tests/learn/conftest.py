"""Fixtures for the learning tests."""

from __future__ import annotations

import numpy as np
import pytest

from .episodes import make_episode


@pytest.fixture
def episode() -> dict[str, np.ndarray]:
    return make_episode()


@pytest.fixture(autouse=True, scope="package")
def one_torch_thread():
    """Tiny tensors gain nothing from a second thread, and the CI machine is shared."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
