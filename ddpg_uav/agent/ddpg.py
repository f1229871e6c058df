"""DDPG (paper section 3.3): configuration, the update formulas (eqs. 18, 21, 23) and the agent.

The formulas are pure functions, each tested on its own (tests/test_ddpg.py):
  td_target      eq. (18) target, DDPG form y = r + gamma (1 - terminated) Q'(s', mu'(s'))
  critic_loss    eq. (18)/(19): mean squared TD error
  actor_loss     eq. (21) as the loss -mean Q(s, mu(s))
  soft_update_   eq. (23): theta' <- tau theta + (1 - tau) theta', in place
``DDPG.update`` chains them in Table 1's order (critic, actor, targets). The training loop (Table 1) lives in
``ddpg_uav.train``; exploration noise (eq. 24) in ``noise.py``; the replay buffer (eq. 22) in ``buffer.py``.
"""

from __future__ import annotations

import contextlib
import copy
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple, Optional

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ddpg_uav.agent.buffer import NStepReplayBatch, ReplayBatch
from ddpg_uav.agent.extras import action_penalty, preactivation_penalty, smoothed_target_action, smoothness_penalty
from ddpg_uav.agent.fast import manual_grad
from ddpg_uav.agent.fast.adam import AdamStep, adam_options, check_state_shapes
from ddpg_uav.agent.fast.precision import autocast_dtype, lowered
from ddpg_uav.agent.fast.products import TORCH_PRODUCTS, onednn_unavailable_reason, update_products
from ddpg_uav.agent.fast.products import describe as describe_products
from ddpg_uav.agent.hyperparams import AgentConfig, GradientMode, NoiseKind, Precision
from ddpg_uav.agent.networks import ActionInput, Activation, Actor, Critic

__all__ = [
    "ActionInput",
    "Activation",
    "AgentConfig",
    "DDPG",
    "GradientMode",
    "NoiseKind",
    "Precision",
    "UpdateMetrics",
    "actor_loss",
    "critic_loss",
    "resolve_device",
    "soft_update_",
    "td_target",
]


def resolve_device(spec: str | torch.device = "auto") -> torch.device:
    """ "auto" -> CUDA when available, else CPU; anything else is parsed by torch.device and checked to exist."""
    if isinstance(spec, torch.device):
        device = spec
    elif spec == "auto":
        return torch.device("cuda") if torch.cuda.is_available() else torch.device("cpu")
    else:
        try:
            device = torch.device(spec)
        except (RuntimeError, TypeError):
            raise ValueError(f"device must be 'auto', 'cpu', 'cuda' or 'cuda:<i>', got {spec!r}") from None
    if device.type == "cuda":
        if not torch.cuda.is_available():
            raise ValueError(f"device must be available, got {str(device)!r} but CUDA is not available")
        if device.index is not None and device.index >= torch.cuda.device_count():
            raise ValueError(f"device must be available, got {str(device)!r} ({torch.cuda.device_count()} GPUs)")
    return device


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

    With n-step returns (``discounts`` given, ``agent.n_steps`` > 1) ``rewards`` are each row's discounted sum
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


def _make_cpu_generator(seed: int | torch.Generator) -> torch.Generator:
    if isinstance(seed, torch.Generator):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed must be an int or a torch.Generator, got {seed!r}")
    gen = torch.Generator()
    gen.manual_seed(int(seed))
    return gen


class DDPG:
    """Actor, critic, their targets and optimizers; ``act`` (eqs. 24/25 without noise) and ``update``.

    Args:
        obs_dim, action_dim: sizes of s and a (a in [-1, 1]; see ``scaling.py`` for env bounds).
        config: AgentConfig (validated here).
        device: where networks live; batches passed to ``update`` must be on it (the replay buffer's device).
        seed: int or CPU ``torch.Generator`` for the weight initialisation. Weights are drawn on the CPU and
            then moved, so a seed gives the same initial networks on every device.
        mirror: the task's (observation, action) mirror signs; ``config.symmetric_actor`` needs them.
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
        gen = _make_cpu_generator(seed)
        hs = [int(h) for h in config.hidden_sizes]
        if config.symmetric_actor and mirror is None:
            raise ValueError("agent.symmetric_actor=true needs the task's left-right mirror signs; none were given")
        self.actor = Actor(
            obs_dim,
            action_dim,
            hs,
            config.activation,
            config.batch_norm,
            config.final_layer_init,
            gen,
            mirror if config.symmetric_actor else None,
        ).to(self.device)
        self.critic = Critic(
            obs_dim,
            action_dim,
            hs,
            config.activation,
            config.batch_norm,
            config.final_layer_init,
            config.action_input,
            gen,
        ).to(self.device)
        # Table 1: the targets start as copies. They never train: eval mode (BN uses the running statistics
        # they receive through eq. 23) and no grad.
        self.actor_target = copy.deepcopy(self.actor).eval().requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).eval().requires_grad_(False)
        self._actor_params = list(self.actor.parameters())
        self._critic_params = list(self.critic.parameters())
        adam_kw = adam_options(self.device)
        self.actor_optimizer = torch.optim.Adam(self._actor_params, lr=config.actor_lr, **adam_kw)
        self.critic_optimizer = torch.optim.Adam(
            self._critic_params, lr=config.critic_lr, weight_decay=config.weight_decay, **adam_kw
        )
        self._actor_step = AdamStep(self.actor_optimizer, self.max_grad_norm)
        self._critic_step = AdamStep(self.critic_optimizer, self.max_grad_norm)
        # Eq. (23) for both networks in one _foreach_lerp_ call: the tensor lists are built once.
        a_f, a_o = _lerp_tensors(self.actor)
        c_f, c_o = _lerp_tensors(self.critic)
        at_f, at_o = _lerp_tensors(self.actor_target)
        ct_f, ct_o = _lerp_tensors(self.critic_target)
        self._soft_src, self._soft_dst = a_f + c_f, at_f + ct_f
        self._copy_src, self._copy_dst = a_o + c_o, at_o + ct_o
        self._manual = config.uses_manual_gradients()
        self._smoothing = config.smoothing()
        # The spatial term's perturbations: a generator of its own (saved in state_dict), so no other stream moves.
        self._smooth_gen: Optional[torch.Generator] = None
        if config.smooth_spatial > 0:
            self._smooth_gen = torch.Generator(device=self.device).manual_seed(gen.initial_seed() + 1)
        self._target_noise_gen: Optional[torch.Generator] = None
        if config.target_noise > 0:
            self._target_noise_gen = torch.Generator(device=self.device).manual_seed(gen.initial_seed() + 2)
        # act() takes the hand-written forward wherever it covers the actor (whatever agent.gradients says):
        # the same addmm / activation kernels as Actor.forward, bit for bit, without the module calls.
        self._manual_forward = manual_grad.unsupported_reason(config.activation, config.batch_norm) is None
        self.precision = Precision(config.precision)
        self._autocast_dtype = autocast_dtype(self.precision, self.device, stacklevel=2)
        self._products = update_products(config.onednn_min_width, self.device, self._autocast_dtype is not None)

    def products_summary(self) -> Optional[str]:
        """For the run's start line: which kernels take the update's matrix products (``products.py``); None where
        no layer is wide enough for ``agent.onednn_min_width`` to matter."""
        weights = [
            (int(m.weight.shape[0]), int(m.weight.shape[1]))
            for net in (self.actor, self.critic)
            for m in net.modules()
            if isinstance(m, nn.Linear)
        ]
        if not self._manual:
            why_not = "the update takes autograd's path, which keeps torch's kernels"
        elif self._autocast_dtype is not None:
            why_not = "agent.precision=bfloat16 leaves the kernels to autocast"
        elif self._products is TORCH_PRODUCTS:  # the reason update_products found, asked again only here
            why_not = onednn_unavailable_reason(self.device) or ""
        else:
            why_not = ""  # oneDNN takes the wide layers: describe names them, no reason needed
        used = self._products if self._manual else TORCH_PRODUCTS
        return describe_products(self.config.onednn_min_width, used, weights, why_not)

    # ------------------------------------------------------------------ acting (eq. 24 / 25)
    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """mu(s) for a batch (N, obs_dim) -> (N, action_dim) float32 in [-1, 1] (eq. 25; add noise for eq. 24).

        Eval mode (BN running statistics) and no grad; the actor's previous mode is restored afterwards.
        A single observation of shape (obs_dim,) gives an action of shape (action_dim,).
        """
        x = torch.as_tensor(obs, dtype=torch.float32, device=self.device)
        single = x.ndim == 1
        if single:
            x = x.unsqueeze(0)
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

    # ------------------------------------------------------------------ learning (eqs. 18, 21, 23)
    def update(self, batch: ReplayBatch | NStepReplayBatch) -> UpdateMetrics:
        """One gradient step of critic (eq. 18) then actor (eq. 21), then the soft target update (eq. 23).

        Table 1's order: the actor step uses the critic just updated. No host synchronisation: the returned
        metrics are 0-d tensors. Gradients by hand (``manual_grad.py``) or by autograd: ``agent.gradients``.
        With ``agent.precision=bfloat16`` each of the two gradient computations runs under its own autocast
        (``_lowered``), which lowers only the matrix products; the losses, the TD target and every parameter
        and optimizer tensor stay float32.
        """
        if self._manual:
            return self._update_manual(batch)
        return self._update_autograd(batch)

    def _lowered(self) -> contextlib.AbstractContextManager[Any]:
        return lowered(self.device, self._autocast_dtype)

    def _update_autograd(self, batch: ReplayBatch | NStepReplayBatch) -> UpdateMetrics:
        """``update`` with autograd's gradients (batch norm, any activation, the CAPS terms)."""
        obs, actions, rewards, next_obs, terms = batch[:5]
        boot_obs, discounts = _bootstrap(batch)
        if self.config.batch_norm:
            # BN must use batch statistics here even if someone left the networks in eval mode.
            self.actor.train()
            self.critic.train()

        # Critic, eq. (18). Gradients come from autograd.grad and go straight into the optimizer's Adam
        # kernel (fast.adam.AdamStep): no .grad fields to zero or accumulate into, no Optimizer.step bookkeeping.
        with self._lowered():
            y = td_target(
                rewards, terms, boot_obs, self._autograd_target_action, self.critic_target, self.gamma, discounts
            )
            q = self.critic(obs, actions).float()  # a no-op in float32
            c_loss = critic_loss(q, y)
            c_grads = torch.autograd.grad(c_loss, self._critic_params)
        self._critic_step(c_grads)

        # Actor, eq. (21), through the critic just updated. Asking autograd for the actor's gradients only
        # leaves every critic gradient untouched and skips computing the critic's weight gradients (the
        # engine prunes those dW products); measured as fast as toggling requires_grad, and simpler.
        with self._lowered():
            a_loss = actor_loss(obs, self.actor, self.critic)
            # The penalties below join the gradient only; the logged actor_loss stays eq. (21)'s.
            extra = action_penalty(self.actor(obs), self.config.action_l2) if self.config.action_l2 > 0 else None
            if self.config.preactivation_l2 > 0:
                pull = preactivation_penalty(
                    self.actor.preactivation(obs), self.config.preactivation_l2, self.config.preactivation_bound
                )
                extra = pull if extra is None else extra + pull
            if self._smoothing:  # CAPS terms
                penalty = smoothness_penalty(
                    obs,
                    next_obs,
                    self.actor,
                    self.config.smooth_temporal,
                    self.config.smooth_spatial,
                    self.config.smooth_sigma,
                    self._smooth_gen,
                )
                if extra is not None:
                    penalty = penalty + extra
                a_grads = torch.autograd.grad(a_loss + penalty, self._actor_params)
            else:
                a_grads = torch.autograd.grad(a_loss if extra is None else a_loss + extra, self._actor_params)
        self._actor_step(a_grads)

        # Targets, eq. (23): both networks, parameters and BN running statistics, in one call.
        with torch.no_grad():
            torch._foreach_lerp_(self._soft_dst, self._soft_src, self.tau)
            if self._copy_dst:
                torch._foreach_copy_(self._copy_dst, self._copy_src)
        return UpdateMetrics(c_loss.detach(), a_loss.detach(), q.detach().mean())

    def _smoothed(self, action: torch.Tensor) -> torch.Tensor:
        if self._target_noise_gen is None:
            return action
        return smoothed_target_action(
            action, self.config.target_noise, self.config.target_noise_clip, self._target_noise_gen
        )

    def _autograd_target_action(self, obs: torch.Tensor) -> torch.Tensor:
        return self._smoothed(self.actor_target(obs))

    def _target_action(self, obs: torch.Tensor) -> torch.Tensor:
        return self._smoothed(manual_grad.actor_forward(self.actor_target, obs, self._products).action)

    def _target_q(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return manual_grad.critic_forward(self.critic_target, obs, action, self._products).q

    @torch.no_grad()
    def _update_manual(self, batch: ReplayBatch | NStepReplayBatch) -> UpdateMetrics:
        """``update`` with the gradients of eqs. (18) and (21) from the hand-derived passes: the same steps in
        the same order, nothing recorded for autograd."""
        obs, actions, rewards, next_obs, terms = batch[:5]
        boot_obs, discounts = _bootstrap(batch)
        n = obs.shape[0]

        # Critic, eq. (18): d/dQ of mean (Q - y)^2 is 2 (Q - y) / B.
        with self._lowered():
            y = td_target(rewards, terms, boot_obs, self._target_action, self._target_q, self.gamma, discounts)
            fwd = manual_grad.critic_forward(self.critic, obs, actions, self._products)
            c_loss = critic_loss(fwd.q, y)
            c_grads = manual_grad.critic_backward(self.critic, fwd, (fwd.q - y).mul_(2.0 / n), self._products)
        self._critic_step(c_grads)

        # Actor, eq. (21): d/dQ of -mean Q(s, mu(s)) is -1 / B; back through the critic to a, then the actor.
        with self._lowered():
            pi = manual_grad.actor_forward(self.actor, obs, self._products)
            q_pi = manual_grad.critic_forward(self.critic, obs, pi.action, self._products)
            a_loss = q_pi.q.mean().neg()
            grad_action = manual_grad.critic_action_grad(
                self.critic, q_pi, q_pi.q.new_full((n,), -1.0 / n), self._products
            )
            if self._smoothing:  # CAPS: its action gradients join eq. (21)'s at mu(s); the logged loss stays (21)
                grad_mu, others = manual_grad.smoothness_action_grads(
                    self.actor,
                    pi,
                    next_obs,
                    self.config.smooth_temporal,
                    self.config.smooth_spatial,
                    self.config.smooth_sigma,
                    self._smooth_gen,
                    self._products,
                )
                grad_action = grad_action + grad_mu
            if self.config.action_l2 > 0:  # d/dmu of weight * mean(mu^2)
                grad_action = grad_action + pi.action.mul(2.0 * self.config.action_l2 / pi.action.numel())
            a_grads = manual_grad.actor_backward(self.actor, pi, grad_action, self._products)
            if self._smoothing:
                for fwd_other, grad_other in others:
                    torch._foreach_add_(
                        a_grads, manual_grad.actor_backward(self.actor, fwd_other, grad_other, self._products)
                    )
        self._actor_step(a_grads)

        # Targets, eq. (23).
        torch._foreach_lerp_(self._soft_dst, self._soft_src, self.tau)
        if self._copy_dst:
            torch._foreach_copy_(self._copy_dst, self._copy_src)
        return UpdateMetrics(c_loss, a_loss, fwd.q.mean())

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict[str, Any]:
        """Networks, targets and optimizer states: tensors and plain data only (torch.load(weights_only=True))."""
        return {
            "obs_dim": self.obs_dim,
            "action_dim": self.action_dim,
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "actor_target": self.actor_target.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "actor_optimizer": self.actor_optimizer.state_dict(),
            "critic_optimizer": self.critic_optimizer.state_dict(),
            **{key: generator.get_state() for key, generator, _ in self._option_generators()},
        }

    def _option_generators(self) -> list[tuple[str, torch.Generator, str]]:
        """The generators that only an option draws from, as (state_dict key, generator, the option), those in use."""
        named = [
            ("smooth_generator", self._smooth_gen, "agent.smooth_spatial > 0"),
            ("target_noise_generator", self._target_noise_gen, "agent.target_noise > 0"),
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
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.actor_target.load_state_dict(state["actor_target"])
        self.critic_target.load_state_dict(state["critic_target"])
        self.actor_optimizer.load_state_dict(state["actor_optimizer"])
        self.critic_optimizer.load_state_dict(state["critic_optimizer"])
        for name, optimizer in (("actor_optimizer", self.actor_optimizer), ("critic_optimizer", self.critic_optimizer)):
            check_state_shapes(name, optimizer)
        for key, generator, option in self._option_generators():
            if key not in state:
                raise ValueError(f"checkpoint has no {key} state, but {option}")
            generator.set_state(state[key])
        # Optimizer.load_state_dict replaces the state tensors: re-cache them.
        self._actor_step = AdamStep(self.actor_optimizer, self.max_grad_norm)
        self._critic_step = AdamStep(self.critic_optimizer, self.max_grad_norm)
