import numpy as np
import pytest
import torch

from dexforce_core.errors import ConfigError
from dexforce_core.learn import MinMaxNormalizer


def test_fitted_range_maps_to_minus_one_one_and_round_trips():
    rng = np.random.default_rng(0)
    data = rng.uniform(-3, 5, size=(200, 16, 4)) * np.array([1, 10, 0.01, 2])
    norm = MinMaxNormalizer.fit({"action": data})
    y = norm.normalize("action", torch.as_tensor(data, dtype=torch.float32))
    flat = y.reshape(-1, 4)
    torch.testing.assert_close(flat.min(0).values, -torch.ones(4), atol=1e-5, rtol=0)
    torch.testing.assert_close(flat.max(0).values, torch.ones(4), atol=1e-5, rtol=0)
    back = norm.unnormalize("action", y)
    np.testing.assert_allclose(back.numpy(), data, rtol=1e-5, atol=1e-5)


def test_constant_features_map_to_zero_without_dividing_by_zero():
    data = np.stack([np.full(50, 0.3), np.linspace(0, 1, 50)], axis=1)
    norm = MinMaxNormalizer.fit({"state": data})
    y = norm.normalize("state", torch.as_tensor(data, dtype=torch.float32))
    assert torch.isfinite(y).all()
    assert y[:, 0].abs().max() < 1e-6
    torch.testing.assert_close(norm.unnormalize("state", y)[:, 0], torch.full((50,), 0.3))


def test_state_dict_round_trip_gives_the_same_maps():
    rng = np.random.default_rng(1)
    norm = MinMaxNormalizer.fit(
        {"state": rng.normal(size=(30, 5)), "object_pose": rng.normal(size=(9, 7))}
    )
    copy = MinMaxNormalizer.from_state_dict({k: v.clone() for k, v in norm.state_dict().items()})
    assert set(copy.keys) == {"state", "object_pose"}
    x = torch.randn(3, 7)
    torch.testing.assert_close(copy.normalize("object_pose", x), norm.normalize("object_pose", x))


def test_bad_inputs_raise_config_error():
    with pytest.raises(ConfigError, match="NaN"):
        MinMaxNormalizer.fit({"state": np.array([[np.nan, 1.0]])})
    with pytest.raises(ConfigError, match="empty"):
        MinMaxNormalizer.fit({"state": np.zeros((0, 3))})
    norm = MinMaxNormalizer.fit({"state": np.zeros((2, 3))})
    with pytest.raises(ConfigError, match="fitted keys: state"):
        norm.normalize("action", torch.zeros(3))
