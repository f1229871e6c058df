"""Actor mu(s; theta^mu) and critic Q(s, a; theta^Q) of DDPG (paper section 3.2, Fig. 6 and Fig. 7).

Both are plain multilayer perceptrons. What the paper leaves open is configuration (AgentConfig in
``ddpg_uav.agent.ddpg``): hidden sizes, activation, the small-uniform initialisation of the last layer
(Lillicrap et al. 2015, section 7), batch normalization (the paper names it among DDPG's techniques), and
where the action enters the critic: at the first layer (the paper's Fig. 7, input [s, a]) or at the second
(Lillicrap et al.).

The forward passes call ``torch.nn.functional`` directly on the layers' parameters instead of calling each
``nn.Linear`` module: the update runs six network passes per gradient step, and at small sizes the
per-module ``__call__`` overhead is a measurable part of the step (see ``ddpg_uav.bench.agent``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from enum import Enum
from typing import NamedTuple

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from torch.nn.utils import skip_init

__all__ = ["ActionInput", "Activation", "Actor", "Critic", "Networks", "init_generator"]


class Activation(str, Enum):
    """Hidden-layer nonlinearity (the paper does not name one; Lillicrap et al. use ReLU)."""

    RELU = "relu"
    TANH = "tanh"
    ELU = "elu"
    SILU = "silu"
    LEAKY_RELU = "leaky_relu"
    # Lower-case aliases: OmegaConf converts strings to enums by member *name*, so these let the command line
    # say `agent.activation=tanh` as well as `=TANH`. Aliases are skipped by iteration and keep one value each.
    relu = "relu"
    tanh = "tanh"
    elu = "elu"
    silu = "silu"
    leaky_relu = "leaky_relu"


class ActionInput(str, Enum):
    """Where the action enters the critic: FIRST = input [s, a] (paper Fig. 7), SECOND = Lillicrap et al."""

    FIRST = "first"
    SECOND = "second"
    first = "first"  # lower-case aliases for OmegaConf, see Activation
    second = "second"


_ACTIVATIONS: dict[str, Callable[[torch.Tensor], torch.Tensor]] = {
    Activation.RELU.value: torch.relu,
    Activation.TANH.value: torch.tanh,
    Activation.ELU.value: F.elu,
    Activation.SILU.value: F.silu,
    Activation.LEAKY_RELU.value: F.leaky_relu,
}


def _activation_fn(activation: Activation | str) -> Callable[[torch.Tensor], torch.Tensor]:
    try:
        return _ACTIVATIONS[Activation(activation).value]
    except ValueError:
        raise ValueError(f"activation must be one of {[a.value for a in Activation]}, got {activation!r}") from None


def _check_sizes(obs_dim: int, action_dim: int, hidden_sizes: Sequence[int], final_layer_init: float) -> None:
    if obs_dim < 1:
        raise ValueError(f"obs_dim must be >= 1, got {obs_dim}")
    if action_dim < 1:
        raise ValueError(f"action_dim must be >= 1, got {action_dim}")
    if len(hidden_sizes) == 0 or any(int(h) < 1 for h in hidden_sizes):
        raise ValueError(f"hidden_sizes must be a non-empty list of positive ints, got {list(hidden_sizes)}")
    if not (final_layer_init >= 0.0 and math.isfinite(final_layer_init)):
        raise ValueError(f"final_layer_init must be finite and >= 0, got {final_layer_init}")


def init_generator(seed: int | torch.Generator) -> torch.Generator:
    """The CPU generator the initial weights are drawn from: ``seed`` itself if it is one, else seeded with it."""
    if isinstance(seed, torch.Generator):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed must be an int or a torch.Generator, got {seed!r}")
    gen = torch.Generator()
    gen.manual_seed(int(seed))
    return gen


def _linear(in_features: int, out_features: int, bound: float | None, generator: torch.Generator | None) -> nn.Linear:
    """A Linear layer initialised from ``generator`` (never the global RNG).

    ``bound=None`` is the fan-in uniform U(-1/sqrt(f), 1/sqrt(f)) of Lillicrap et al. (also PyTorch's default
    scale); a number is the small uniform of the output layers. ``skip_init`` avoids drawing PyTorch's default
    init from the global RNG only to overwrite it.
    """
    layer = skip_init(nn.Linear, in_features, out_features)
    b = 1.0 / math.sqrt(in_features) if bound is None else bound
    with torch.no_grad():
        layer.weight.uniform_(-b, b, generator=generator)
        layer.bias.uniform_(-b, b, generator=generator)
    return layer


class Actor(nn.Module):
    """Deterministic policy mu(s; theta^mu) -> a in [-1, 1]^A (paper eq. 20, Fig. 6).

    Layout: [BN(s)] -> (Linear -> [BN] -> act) per hidden size -> Linear -> tanh. With ``batch_norm`` the
    state input and every hidden layer are batch-normalised, as in Lillicrap et al.; eval mode then uses the
    running statistics (acting, eq. 25, and the target network).

    ``mirror`` = (S, A), the task's left-right mirror as sign vectors of the observation and the action (the
    env's ``mirror_signs``), makes the actor mirror-symmetric by construction: with z(s) the layout's output
    before the tanh, mu(s) = tanh((z(s) + A z(S s)) / 2), so mu(S s) = A mu(s) for any weights (a mirrored
    state gets the mirrored command; with A = -1 the actor is odd in the signed entries and commands 0 on the
    line of sight), to float32 rounding: the matrix kernels may round a row differently by its place in a
    small batch (~1e-9 here). Both halves run as one batch of 2B through the same layers.
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        hidden_sizes: Sequence[int],
        activation: Activation | str = Activation.RELU,
        batch_norm: bool = False,
        final_layer_init: float = 3e-3,
        generator: torch.Generator | None = None,
        mirror: tuple[Sequence[float] | np.ndarray, Sequence[float] | np.ndarray] | None = None,
    ) -> None:
        super().__init__()
        _check_sizes(obs_dim, action_dim, hidden_sizes, final_layer_init)
        self.obs_dim = int(obs_dim)
        self.action_dim = int(action_dim)
        self.batch_norm = bool(batch_norm)
        self._act = _activation_fn(activation)
        sizes = [self.obs_dim, *(int(h) for h in hidden_sizes)]
        self.hidden = nn.ModuleList(_linear(i, o, None, generator) for i, o in zip(sizes[:-1], sizes[1:]))
        # Small uniform last layer: initial actions near 0, away from tanh saturation (Lillicrap et al.).
        self.out = _linear(sizes[-1], self.action_dim, final_layer_init, generator)
        self.input_norm = nn.BatchNorm1d(self.obs_dim) if self.batch_norm else None
        self.norms = nn.ModuleList(nn.BatchNorm1d(h) for h in sizes[1:]) if self.batch_norm else None
        self.mirror_obs: torch.Tensor | None
        self.mirror_action: torch.Tensor | None
        obs_signs, action_signs = (None, None) if mirror is None else _mirror_signs(mirror, obs_dim, action_dim)
        # not persistent: the signs come from the task with every construction, so checkpoints keep their keys
        self.register_buffer("mirror_obs", obs_signs, persistent=False)
        self.register_buffer("mirror_action", action_signs, persistent=False)

    def mirror(self) -> tuple[list[float], list[float]] | None:
        """The (S, A) sign vectors the actor is symmetric under, or None for a plain actor."""
        if self.mirror_obs is None or self.mirror_action is None:
            return None
        return self.mirror_obs.tolist(), self.mirror_action.tolist()

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Actions for a batch of (normalised) observations, shape (B, obs_dim) -> (B, action_dim)."""
        return torch.tanh(self.preactivation(obs))

    def preactivation(self, obs: torch.Tensor) -> torch.Tensor:
        """The actor's output before its tanh, mu(s) = tanh(preactivation(s)); a symmetric actor's is the
        mirrored average (z(s) + A z(S s)) / 2."""
        if self.mirror_obs is None or self.mirror_action is None:
            return self._preactivation(obs)
        n = obs.shape[0]
        both = self._preactivation(torch.cat((obs, obs * self.mirror_obs)))
        return 0.5 * (both[:n] + self.mirror_action * both[n:])

    def _preactivation(self, obs: torch.Tensor) -> torch.Tensor:
        x = obs
        if self.norms is None:
            for layer in self.hidden:
                x = self._act(F.linear(x, layer.weight, layer.bias))
        else:
            assert self.input_norm is not None
            x = self.input_norm(x)
            for layer, norm in zip(self.hidden, self.norms):
                x = self._act(norm(F.linear(x, layer.weight, layer.bias)))
        return F.linear(x, self.out.weight, self.out.bias)


def _mirror_signs(
    mirror: tuple[Sequence[float] | np.ndarray, Sequence[float] | np.ndarray], obs_dim: int, action_dim: int
) -> tuple[torch.Tensor, torch.Tensor]:
    obs_signs, action_signs = (torch.as_tensor(np.asarray(m, dtype=np.float32).reshape(-1)) for m in mirror)
    for name, signs, dim in (("observation", obs_signs, obs_dim), ("action", action_signs, action_dim)):
        if signs.numel() != dim or not bool(((signs == 1) | (signs == -1)).all()):
            raise ValueError(f"the actor's mirror needs {dim} {name} signs of +1 or -1, got {signs.tolist()}")
    return obs_signs, action_signs


class Critic(nn.Module):
    """Action value Q(s, a; theta^Q) -> (B,) (paper eq. 15, Fig. 7).

    ``action_input=FIRST``: Linear([s, a]) -> act -> ... -> Linear -> Q (the paper's input [s, a]).
    ``action_input=SECOND``: Linear(s) -> act -> Linear([h, a]) -> act -> ... -> Q (Lillicrap et al.); with one
    hidden layer the action enters the output layer. With ``batch_norm`` the state input and the layers before
    the action enters are batch-normalised (Lillicrap et al.: "all layers of the Q network prior to the action
    input").
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        hidden_sizes: Sequence[int],
        activation: Activation | str = Activation.RELU,
        batch_norm: bool = False,
        final_layer_init: float = 3e-3,
        action_input: ActionInput | str = ActionInput.FIRST,
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__()
        _check_sizes(obs_dim, action_dim, hidden_sizes, final_layer_init)
        try:
            self.action_input = ActionInput(action_input)
        except ValueError:
            raise ValueError(
                f"action_input must be one of {[a.value for a in ActionInput]}, got {action_input!r}"
            ) from None
        self.obs_dim = int(obs_dim)
        self.action_dim = int(action_dim)
        self.batch_norm = bool(batch_norm)
        self._act = _activation_fn(activation)
        hs = [int(h) for h in hidden_sizes]
        # Index of the layer whose input is [x, a]; len(hs) means the output layer.
        self._action_layer = 0 if self.action_input is ActionInput.FIRST else 1
        ins = [self.obs_dim, *hs]
        ins[self._action_layer] += self.action_dim
        self.hidden = nn.ModuleList(_linear(i, o, None, generator) for i, o in zip(ins[:-1], hs))
        self.out = _linear(ins[-1], 1, final_layer_init, generator)
        self.input_norm = nn.BatchNorm1d(self.obs_dim) if self.batch_norm else None
        n_pre = self._action_layer  # hidden layers that see the state only
        self.norms = nn.ModuleList(nn.BatchNorm1d(h) for h in hs[:n_pre]) if self.batch_norm else None

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Q values for a batch, (B, obs_dim), (B, action_dim) -> (B,)."""
        x = obs
        if self.input_norm is not None:
            x = self.input_norm(x)
        for i, layer in enumerate(self.hidden):
            if i == self._action_layer:
                x = torch.cat((x, action), dim=1)
            x = F.linear(x, layer.weight, layer.bias)
            if self.norms is not None and i < len(self.norms):
                x = self.norms[i](x)
            x = self._act(x)
        if self._action_layer == len(self.hidden):
            x = torch.cat((x, action), dim=1)
        # addmv gives (B,) directly, and its backward is an outer product instead of a K=1 GEMM: measured
        # 13-16 us faster per forward+backward than linear + squeeze at widths 64 and 256 on this CPU.
        # Under bfloat16 autocast x is bfloat16 and addmv (not an autocast op) wants one dtype: float32 here.
        return torch.addmv(
            self.out.bias, x if x.dtype == self.out.weight.dtype else x.float(), self.out.weight.view(-1)
        )


class Networks(NamedTuple):
    """DDPG's four networks (Table 1): the online actor and critic, and their targets."""

    actor: Actor
    critic: Critic
    actor_target: Actor
    critic_target: Critic
