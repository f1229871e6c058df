"""DDPG (paper section 3.3): the update's formulas (eqs. 18, 21, 23 and the research extras' terms) and the agent.

The formulas are pure functions, each tested on its own (tests/test_ddpg.py):
  td_target      eq. (18) target, DDPG form y = r + gamma (1 - terminated) Q'(s', mu'(s'))
  critic_loss    eq. (18)/(19): mean squared TD error
  actor_loss     eq. (21) as the loss -mean Q(s, mu(s))
  soft_update_   eq. (23): theta' <- tau theta + (1 - tau) theta', in place
``DDPG.update`` chains them in Table 1's order (critic, actor, targets), with the research extras' terms of
``extras.py`` where ``AgentConfig`` switches them on. It hands the networks' passes and gradients to an
``UpdateStrategy``: ``AutogradUpdate`` below, or the hand-derived ``fast.manual.ManualUpdate`` (``agent.gradients``),
the same maths. The training loop (Table 1) lives in ``ddpg_uav.train``; exploration noise (eq. 24) in
``noise.py``; the replay buffer (eq. 22) in ``buffer.py``; the hyperparameters in ``hyperparams.py``.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple, Optional, Protocol

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from ddpg_uav.agent.buffer import NStepReplayBatch, ReplayBatch
from ddpg_uav.agent.extras import action_penalty, preactivation_penalty, smoothed_target_action, smoothness_penalty
from ddpg_uav.agent.fast import manual_grad
from ddpg_uav.agent.fast.adam import AdamStep, adam_options, check_state_shapes
from ddpg_uav.agent.fast.manual_update import ManualUpdate
from ddpg_uav.agent.fast.precision import autocast_dtype, lowered
from ddpg_uav.agent.fast.products import TORCH_PRODUCTS, describe, linear_shapes
from ddpg_uav.agent.hyperparams import AgentConfig, GradientMode, NoiseKind, Precision, ResearchExtras, resolve_device
from ddpg_uav.agent.networks import ActionInput, Activation, Actor, Critic, Networks, init_generator

# What a checkpoint holds of the agent, in its order, besides the dims and the options' generators.
_SAVED = ("actor", "critic", "actor_target", "critic_target", "actor_optimizer", "critic_optimizer")

__all__ = [
    "ActionInput",
    "Activation",
    "AgentConfig",
    "AutogradUpdate",
    "DDPG",
    "GradientMode",
    "NoiseKind",
    "Precision",
    "ResearchExtras",
    "UpdateMetrics",
    "UpdateStrategy",
    "actor_loss",
    "critic_loss",
    "resolve_device",
    "soft_update_",
    "td_target",
]


class UpdateMetrics(NamedTuple):
    """0-d detached tensors from one ``DDPG.update`` (read them every K steps to avoid a host sync)."""

    critic_loss: torch.Tensor
    actor_loss: torch.Tensor
    q_mean: torch.Tensor


@torch.no_grad()
def td_target(
    rewards: torch.Tensor,
    terminations: torch.Tensor,
    next_observations: torch.Tensor,
    actor_target: Callable[[torch.Tensor], torch.Tensor],
    critic_target: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    gamma: float,
    discounts: Optional[torch.Tensor] = None,
) -> torch.Tensor:
    """TD target of the critic loss, eq. (18), in DDPG's correct form (PAPER-NOTES item 4):

        y = r + gamma (1 - terminated) Q'(s', mu'(s'))

    The paper prints ``max_a' Q'(s, a)``: that is a misprint (max over a continuous action is what DDPG
    replaces by the target actor mu', and the bootstrap is at the next state s'). Only `terminated` rows stop
    the bootstrap; truncated (time-limit) rows are stored with terminated = 0, so they bootstrap.

    With n-step returns (``discounts`` given, ``agent.extras.n_steps`` > 1) ``rewards`` are each row's discounted sum
    of m rewards, ``next_observations`` the state m decisions on and ``discounts`` gamma^m:
    y = R + gamma^m (1 - terminated) Q'(s_{t+m}, mu'(s_{t+m})); ``gamma`` is then unused.
    """
    next_q = critic_target(next_observations, actor_target(next_observations)).float()  # a no-op in float32
    if discounts is not None:
        return torch.addcmul(rewards, (1.0 - terminations).mul_(discounts), next_q)
    # r + gamma * (1 - d) * Q' as two fused ops (rsub, addcmul) instead of four.
    return torch.addcmul(rewards, 1.0 - terminations, next_q, value=gamma)


def _bootstrap(batch: ReplayBatch | NStepReplayBatch) -> tuple[torch.Tensor, Optional[torch.Tensor]]:
    """(the states eq. (18) bootstraps from, their discounts): an n-step batch's own; s' and None (gamma) for a
    one-step one."""
    if isinstance(batch, NStepReplayBatch):
        return batch.bootstrap_observations, batch.discounts
    return batch.next_observations, None


def critic_loss(q: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Eq. (18) averaged over the minibatch (the expectation of eq. 19): mean (y - Q(s, a))^2."""
    return F.mse_loss(q, target)


def actor_loss(observations: torch.Tensor, actor: nn.Module, critic: nn.Module) -> torch.Tensor:
    """Eq. (21) as a loss: -mean Q(s, mu(s)); its gradient in theta^mu is -E[grad_a Q grad_theta mu]."""
    return critic(observations, actor(observations)).float().mean().neg()  # float(): a no-op in float32


def _lerp_tensors(module: nn.Module) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
    """(float tensors to interpolate, other buffers to copy): parameters plus BN running stats (the persistent
    buffers; a symmetric actor's mirror signs are constants of the task)."""
    floats: list[torch.Tensor] = list(module.parameters())
    others: list[torch.Tensor] = []
    saved = {id(t) for t in module.state_dict(keep_vars=True).values()}
    for b in module.buffers():
        if id(b) in saved:
            (floats if b.is_floating_point() else others).append(b)
    return floats, others


@torch.no_grad()
def soft_update_(
    target: nn.Module | Sequence[torch.Tensor],
    source: nn.Module | Sequence[torch.Tensor],
    tau: float,
) -> None:
    """Eq. (23), in place: theta' <- tau theta + (1 - tau) theta' = lerp(theta', theta, tau).

    Modules: parameters and floating-point buffers (batch-norm running mean and variance) are interpolated,
    integer buffers (BN's num_batches_tracked) copied. Tensor sequences: interpolated pairwise.
    """
    if not 0.0 <= tau <= 1.0:
        raise ValueError(f"tau must be in [0, 1], got {tau}")
    if isinstance(target, nn.Module) != isinstance(source, nn.Module):
        raise ValueError("target and source must both be modules or both be tensor sequences")
    if isinstance(target, nn.Module):
        assert isinstance(source, nn.Module)
        t_f, t_o = _lerp_tensors(target)
        s_f, s_o = _lerp_tensors(source)
    else:
        t_f, t_o, s_f, s_o = list(target), [], list(source), []  # type: ignore[arg-type]
    if len(t_f) != len(s_f) or len(t_o) != len(s_o):
        raise ValueError(f"target and source must have the same tensors, got {len(t_f)} and {len(s_f)}")
    torch._foreach_lerp_(t_f, s_f, tau)
    if t_o:
        torch._foreach_copy_(t_o, s_o)


class UpdateStrategy(Protocol):
    """What ``DDPG.update`` hands off: eq. (18)'s target passes and the gradients of eqs. (18) and (21), by
    ``AutogradUpdate`` (below) or ``fast.manual.ManualUpdate`` (``AgentConfig.uses_manual_gradients``)."""

    def target_action(self, obs: Tensor) -> Tensor:
        """mu'(s'), before TD3's smoothing."""

    def target_q(self, obs: Tensor, action: Tensor) -> Tensor:
        """Q'(s', a')."""

    def critic_gradients(self, obs: Tensor, actions: Tensor, y: Tensor) -> tuple[Tensor, Tensor, Sequence[Tensor]]:
        """(eq. 18's loss, Q(s, a), its gradient in theta^Q, in ``critic.parameters()`` order)."""

    def actor_gradients(self, obs: Tensor, next_obs: Tensor) -> tuple[Tensor, Sequence[Tensor]]:
        """(eq. 21's loss, the gradient in theta^mu of that loss plus the extras' terms)."""

    def describe_products(self) -> Optional[str]:
        """The run's start line on the update's matrix kernels (``fast/products.py``), None where moot."""


class AutogradUpdate:
    """``UpdateStrategy`` by autograd: every network (batch norm, any activation, the symmetric actor) and every
    extra term. Gradients come from ``torch.autograd.grad``, never ``.grad`` fields (they go straight into
    ``fast.adam.AdamStep``)."""

    def __init__(self, nets: Networks, config: AgentConfig, smooth_generator: Optional[torch.Generator]) -> None:
        self.nets, self.config, self._smooth_gen = nets, config, smooth_generator
        self._actor_params = list(nets.actor.parameters())
        self._critic_params = list(nets.critic.parameters())
        self._smoothing = config.smoothing()

    def target_action(self, obs: Tensor) -> Tensor:
        return self.nets.actor_target(obs)

    def target_q(self, obs: Tensor, action: Tensor) -> Tensor:
        return self.nets.critic_target(obs, action)

    def critic_gradients(self, obs: Tensor, actions: Tensor, y: Tensor) -> tuple[Tensor, Tensor, Sequence[Tensor]]:
        if self.config.batch_norm:  # BN must use batch statistics here even if someone left eval mode on
            self.nets.actor.train()
            self.nets.critic.train()
        q = self.nets.critic(obs, actions).float()  # a no-op in float32
        loss = critic_loss(q, y)
        return loss, q, torch.autograd.grad(loss, self._critic_params)

    def actor_gradients(self, obs: Tensor, next_obs: Tensor) -> tuple[Tensor, Sequence[Tensor]]:
        # The actor's gradients only: every critic gradient is left alone and the engine prunes the critic's dW
        # products (measured as fast as toggling requires_grad, and simpler).
        loss = actor_loss(obs, self.nets.actor, self.nets.critic)
        extra = self._extra_terms(obs, next_obs)  # they join the gradient only; the logged loss stays eq. (21)'s
        return loss, torch.autograd.grad(loss if extra is None else loss + extra, self._actor_params)

    def _extra_terms(self, obs: Tensor, next_obs: Tensor) -> Optional[Tensor]:
        """The actor loss's research extras, CAPS + (action penalty + preactivation pull), those switched on."""
        x, actor = self.config.extras, self.nets.actor
        extra = action_penalty(actor(obs), x.action_l2) if x.action_l2 > 0 else None
        if x.preactivation_l2 > 0:
            pull = preactivation_penalty(actor.preactivation(obs), x.preactivation_l2, x.preactivation_bound)
            extra = pull if extra is None else extra + pull
        if not self._smoothing:
            return extra
        weights = (x.smooth_temporal, x.smooth_spatial, x.smooth_sigma)
        caps = smoothness_penalty(obs, next_obs, actor, *weights, self._smooth_gen)
        return caps if extra is None else caps + extra

    def describe_products(self) -> Optional[str]:
        why_not, shapes = "the update takes autograd's path, which keeps torch's kernels", linear_shapes(*self.nets[:2])
        return describe(self.config.onednn_min_width, TORCH_PRODUCTS, shapes, why_not)


class DDPG:
    """Actor, critic, their targets and optimizers; ``act`` (eqs. 24/25 without noise) and ``update``.

    Args:
        obs_dim, action_dim: sizes of s and a (a in [-1, 1]; see ``scaling.py`` for env bounds).
        config: AgentConfig (validated here).
        device: where networks live; batches passed to ``update`` must be on it (the replay buffer's device).
        seed: int or CPU ``torch.Generator`` for the weight initialisation. Weights are drawn on the CPU and
            then moved, so a seed gives the same initial networks on every device.
        mirror: the task's (observation, action) mirror signs; ``config.extras.symmetric_actor`` needs them.
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        config: AgentConfig,
        device: torch.device | str,
        seed: int | torch.Generator,
        mirror: Optional[tuple[Sequence[float] | np.ndarray, Sequence[float] | np.ndarray]] = None,
    ) -> None:
        config.validate()
        self.config = config
        self.obs_dim, self.action_dim = int(obs_dim), int(action_dim)
        self.device = torch.device(device)
        self.gamma, self.tau = float(config.gamma), float(config.tau)
        self.max_grad_norm = None if config.max_grad_norm is None else float(config.max_grad_norm)
        gen = init_generator(seed)
        self.actor, self.critic = self._networks(gen, mirror)
        # Table 1: the targets start as copies. They never train: eval mode (BN uses the running statistics
        # they receive through eq. 23) and no grad.
        self.actor_target = copy.deepcopy(self.actor).eval().requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).eval().requires_grad_(False)
        options = adam_options(self.device)
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=config.actor_lr, **options)
        self.critic_optimizer = torch.optim.Adam(
            self.critic.parameters(), lr=config.critic_lr, weight_decay=config.weight_decay, **options
        )
        self._new_adam_steps()
        nets = Networks(self.actor, self.critic, self.actor_target, self.critic_target)
        # Eq. (23) for both networks in one _foreach_lerp_ call: the tensor lists are built once.
        (a_f, a_o), (c_f, c_o), (at_f, at_o), (ct_f, ct_o) = (_lerp_tensors(net) for net in nets)
        self._soft_src, self._soft_dst = a_f + c_f, at_f + ct_f
        self._copy_src, self._copy_dst = a_o + c_o, at_o + ct_o
        # The options' draws come from generators of their own (saved in state_dict), so no other stream moves.
        self._smooth_gen = self._option_generator(config.extras.smooth_spatial > 0, gen.initial_seed() + 1)
        self._target_noise_gen = self._option_generator(config.extras.target_noise > 0, gen.initial_seed() + 2)
        # act() takes the hand-written forward wherever it covers the actor (whatever agent.gradients says):
        # the same addmm / activation kernels as Actor.forward, bit for bit, without the module calls.
        self._manual_forward = manual_grad.unsupported_reason(config.activation, config.batch_norm) is None
        self.precision = Precision(config.precision)
        self._autocast_dtype = autocast_dtype(self.precision, self.device, stacklevel=2)
        self.strategy: UpdateStrategy = (
            ManualUpdate(nets, config, self._smooth_gen, self._autocast_dtype is not None, self.device)
            if config.uses_manual_gradients()
            else AutogradUpdate(nets, config, self._smooth_gen)
        )

    def _networks(self, gen: torch.Generator, mirror: Optional[tuple[Any, Any]]) -> tuple[Actor, Critic]:
        cfg, hs = self.config, [int(h) for h in self.config.hidden_sizes]
        if cfg.extras.symmetric_actor and mirror is None:
            raise ValueError("agent.extras.symmetric_actor=true needs the task's left-right mirror signs; none given")
        signs = mirror if cfg.extras.symmetric_actor else None
        args = (self.obs_dim, self.action_dim, hs, cfg.activation, cfg.batch_norm, cfg.final_layer_init)
        return Actor(*args, gen, signs).to(self.device), Critic(*args, cfg.action_input, gen).to(self.device)

    def _option_generator(self, used: bool, seed: int) -> Optional[torch.Generator]:
        return torch.Generator(device=self.device).manual_seed(seed) if used else None

    def _new_adam_steps(self) -> None:
        """(Re)bind the Adam steps to the optimizers' state tensors (Optimizer.load_state_dict replaces them)."""
        self._actor_step = AdamStep(self.actor_optimizer, self.max_grad_norm)
        self._critic_step = AdamStep(self.critic_optimizer, self.max_grad_norm)

    def products_summary(self) -> Optional[str]:
        """The run's start line on the update's matrix kernels (``fast/products.py``), None where moot."""
        return self.strategy.describe_products()

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """mu(s) for a batch (N, obs_dim) -> (N, action_dim) float32 in [-1, 1] (eq. 25; add noise for eq. 24).

        Eval mode (BN running statistics) and no grad; the actor's previous mode is restored afterwards.
        A single observation of shape (obs_dim,) gives an action of shape (action_dim,).
        """
        x = torch.as_tensor(obs, dtype=torch.float32, device=self.device)
        single = x.ndim == 1
        x = x.unsqueeze(0) if single else x
        if x.ndim != 2 or x.shape[1] != self.obs_dim:
            raise ValueError(f"obs must have shape (N, {self.obs_dim}), got {tuple(np.shape(obs))}")
        if self.config.batch_norm:
            was_training = self.actor.training
            self.actor.eval()
            try:
                a = self.actor(x)
            finally:
                self.actor.train(was_training)
        else:
            # Without BN the actor computes the same in either mode, so the eval()/train() round trip (a
            # recursive walk over the module tree, measured ~0.2 ms of a ~0.5 ms act at [64,64]) is skipped.
            a = manual_grad.actor_forward(self.actor, x).action if self._manual_forward else self.actor(x)
        out = a.cpu().numpy()
        return out[0] if single else out

    def update(self, batch: ReplayBatch | NStepReplayBatch) -> UpdateMetrics:
        """One gradient step of critic (eq. 18) then actor (eq. 21), then the soft target update (eq. 23).

        Table 1's order: the actor step uses the critic just updated. No host synchronisation: the returned
        metrics are 0-d tensors. The passes and gradients come from ``self.strategy`` (``agent.gradients``).
        Under ``agent.precision=bfloat16`` each of the two gradient computations runs under its own autocast
        (``fast/precision.py``), which lowers only the matrix products; the losses, the TD target and every
        parameter and optimizer tensor stay float32.
        """
        obs, actions, rewards, next_obs, terms = batch[:5]
        boot_obs, discounts = _bootstrap(batch)
        strategy = self.strategy

        # Critic, eq. (18), then one Adam step (AdamStep: gradient clipping, then the optimizer's Adam kernel).
        with lowered(self.device, self._autocast_dtype):
            y = td_target(rewards, terms, boot_obs, self._target_action, strategy.target_q, self.gamma, discounts)
            c_loss, q, c_grads = strategy.critic_gradients(obs, actions, y)
        self._critic_step(c_grads)

        # Actor, eq. (21), through the critic just updated.
        with lowered(self.device, self._autocast_dtype):
            a_loss, a_grads = strategy.actor_gradients(obs, next_obs)
        self._actor_step(a_grads)

        # Targets, eq. (23): both networks, parameters and BN running statistics, in one call.
        with torch.no_grad():
            torch._foreach_lerp_(self._soft_dst, self._soft_src, self.tau)
            if self._copy_dst:
                torch._foreach_copy_(self._copy_dst, self._copy_src)
        return UpdateMetrics(c_loss.detach(), a_loss.detach(), q.detach().mean())

    def _target_action(self, obs: Tensor) -> Tensor:
        """Eq. (18)'s mu'(s'), with TD3's smoothing under ``agent.extras.target_noise`` > 0."""
        action = self.strategy.target_action(obs)
        if self._target_noise_gen is None:
            return action
        x = self.config.extras
        return smoothed_target_action(action, x.target_noise, x.target_noise_clip, self._target_noise_gen)

    def state_dict(self) -> dict[str, Any]:
        """Networks, targets and optimizer states: tensors and plain data only (torch.load(weights_only=True))."""
        return {
            "obs_dim": self.obs_dim,
            "action_dim": self.action_dim,
            **{name: getattr(self, name).state_dict() for name in _SAVED},
            **{key: generator.get_state() for key, generator, _ in self._option_generators()},
        }

    def _option_generators(self) -> list[tuple[str, torch.Generator, str]]:
        """The generators that only an option draws from, as (state_dict key, generator, the option), those in use."""
        named = [
            ("smooth_generator", self._smooth_gen, "agent.extras.smooth_spatial > 0"),
            ("target_noise_generator", self._target_noise_gen, "agent.extras.target_noise > 0"),
        ]
        return [(key, generator, option) for key, generator, option in named if generator is not None]

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a ``state_dict()`` into networks built with the same dims and config (copies in place)."""
        if int(state["obs_dim"]) != self.obs_dim or int(state["action_dim"]) != self.action_dim:
            raise ValueError(
                f"checkpoint dims must be (obs {self.obs_dim}, action {self.action_dim}), "
                f"got (obs {state['obs_dim']}, action {state['action_dim']})"
            )
        # load_state_dict copies into the existing tensors, so the cached foreach lists stay valid.
        for name in _SAVED:
            getattr(self, name).load_state_dict(state[name])
        check_state_shapes("actor_optimizer", self.actor_optimizer)
        check_state_shapes("critic_optimizer", self.critic_optimizer)
        for key, generator, option in self._option_generators():
            if key not in state:
                raise ValueError(f"checkpoint has no {key} state, but {option}")
            generator.set_state(state[key])
        self._new_adam_steps()
