"""ObservationScaler: the affine map of observations to [-1, 1] that the networks see."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from ddpg_uav.policy import ObservationScaler


def test_bounds_map_to_the_unit_box() -> None:
    space = spaces.Box(np.float32([0.0, -2.0]), np.float32([10.0, 2.0]))
    scale = ObservationScaler.for_space(space, already_normalized=False)
    out = scale(np.float32([[0.0, -2.0], [10.0, 2.0], [5.0, 0.0]]))
    np.testing.assert_allclose(out, [[-1.0, -1.0], [1.0, 1.0], [0.0, 0.0]], atol=1e-7)
    assert out.dtype == np.float32


def test_identity_scaler_is_an_exact_copy() -> None:
    # the UAV envs' observations are already normalised: offset 0, scale 1, and (x - 0) * 1 == x bit for bit
    space = spaces.Box(-np.inf, np.inf, (3,), np.float32)
    scale = ObservationScaler.for_space(space, already_normalized=True)
    obs = np.float32([[0.5, -0.0, np.nan], [1e-30, -3.0, 7.0]])
    out = scale(obs)
    general = (obs - scale.offset) * scale.scale
    np.testing.assert_array_equal(out.view(np.int32), general.view(np.int32))
    assert out is not obs and out.dtype == np.float32
    out[0, 0] = 9.0
    assert obs[0, 0] == np.float32(0.5)  # a copy: the caller's array is never aliased
