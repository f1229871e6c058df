"""Action scaling between the networks' [-1, 1] and arbitrary, asymmetric Box bounds."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ddpg_uav.agent.scaling import ActionScaler, scale_action, unscale_action

LOW = np.array([-2.0, 0.0], dtype=np.float32)
HIGH = np.array([1.0, 10.0], dtype=np.float32)


def test_scale_maps_corners_and_midpoint_of_asymmetric_bounds() -> None:
    u = np.array([[-1.0, -1.0], [1.0, 1.0], [0.0, 0.0], [0.5, -0.5]], dtype=np.float32)
    a = scale_action(u, LOW, HIGH)
    np.testing.assert_allclose(a, [[-2.0, 0.0], [1.0, 10.0], [-0.5, 5.0], [0.25, 2.5]], rtol=0, atol=1e-6)
    assert a.dtype == np.float32


def test_unscale_inverts_scale_numpy_and_torch() -> None:
    u = np.random.default_rng(0).uniform(-1, 1, (100, 2)).astype(np.float32)
    np.testing.assert_allclose(unscale_action(scale_action(u, LOW, HIGH), LOW, HIGH), u, atol=1e-6)
    t = torch.from_numpy(u)
    st = scale_action(t, LOW, HIGH)
    assert isinstance(st, torch.Tensor) and st.dtype == torch.float32
    np.testing.assert_allclose(st.numpy(), scale_action(u, LOW, HIGH), atol=1e-6)
    torch.testing.assert_close(unscale_action(st, LOW, HIGH), t, atol=1e-6, rtol=0)


def test_symmetric_unit_box_is_the_identity() -> None:
    u = np.linspace(-1, 1, 7)[:, None]
    np.testing.assert_allclose(scale_action(u, np.array([-1.0]), np.array([1.0])), u)


@pytest.mark.parametrize(
    ("low", "high", "msg"),
    [
        (np.array([0.0]), np.array([0.0]), "low < high"),
        (np.array([0.0, 1.0]), np.array([1.0]), "one shape"),
        (np.array([-np.inf]), np.array([1.0]), "finite"),
    ],
)
def test_bad_bounds_raise(low: np.ndarray, high: np.ndarray, msg: str) -> None:
    with pytest.raises(ValueError, match=msg):
        scale_action(np.zeros((1, low.shape[0])), low, high)
    with pytest.raises(ValueError, match=msg):
        ActionScaler(low, high)


@pytest.mark.parametrize(("low", "high"), [(LOW, HIGH), (np.float32([-1.0]), np.float32([1.0]))])
def test_action_scaler_gives_scale_actions_bits(low: np.ndarray, high: np.ndarray) -> None:
    # the training loop's per-step map: the same float32 result as scale_action, including the (u + 1) - 1
    # rounding of the unit box (tiny u map to 0 both ways)
    u = np.random.default_rng(1).uniform(-1, 1, (1000, low.shape[0])).astype(np.float32)
    u[:3] = np.array([[1e-9], [-0.0], [1.0]], dtype=np.float32)
    out = ActionScaler(low, high)(u)
    assert out.dtype == np.float32
    np.testing.assert_array_equal(out.view(np.int32), scale_action(u, low, high).view(np.int32))
