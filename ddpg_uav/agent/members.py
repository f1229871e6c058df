"""N independent DDPG agents side by side in one process (issue 44): the members of a seed group.

Member k is one ``DDPG`` of its own seed: its actor, critic, their targets (eq. 23) and its two Adam states are
member k's slices of tensors stacked on a leading member axis, and one ``update`` takes every active member's
gradient step (eqs. 18, 21, 23) through batched products (``stacked.py``) instead of N chains of small kernels.
Nothing mixes between members: each has its own minibatch, losses, gradient-norm clip, Adam moments and step
count, and its own soft target update. Built from N ordinary agents (``Members.from_agents``, or ``Members`` from
their seeds), each member starts with exactly that agent's weights; ``member_state_dict(k)`` is exactly the
layout of ``DDPG.state_dict()``, so a member's checkpoint is a single run's checkpoint and back.

The gradients come by hand (``stacked.py``'s batched ``manual_grad`` chain) where they cover the networks (ReLU or
tanh, ``agent.gradients`` auto or manual), through autograd over the same batched forward otherwise
(``agent.gradients=autograd``, another activation, or CAPS's temporal term ``agent.extras.smooth_temporal``, which the
actor loss then carries per member as the single agent's does). Either equals each member's single ``DDPG.update`` to
float32 rounding (tests/test_members.py), not bit for bit: a batched product of several members sums in another
order than a plain one (one member by hand rounds as the single agent with torch's kernels does, bit for bit on
this CPU). ``agent.onednn_min_width`` (the single agent's oneDNN products) is ignored: every product is a batched
torch product (on the AVX2 box of bench/amd-epyc-avx2/members.json the single agent's oneDNN path was no faster
than its torch kernels at [256, 256]; a per-member oneDNN loop for the wide layers is the thing to try on AVX-512).

Adam is elementwise, so one fused Adam call over the stacked tensors is N Adams, as long as the members share a
step count (the bias corrections); when they do not (a member reloaded or restarted) or when some members are
stopped, the call takes member slices instead, each with its own step. A stopped member (``set_active``) costs
nothing: its rows are not in the batch, its weights, targets, moments and step count do not move.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, NamedTuple, TypeVar

import numpy as np
import torch
from torch import Tensor

# Only the package's public names (agent/__init__.py) and networks.py: ddpg.py's insides may move.
from ddpg_uav.agent import DDPG, AgentConfig, NStepReplayBatch, ReplayBatch, UpdateMetrics, stacked, td_target
from ddpg_uav.agent.networks import ActionInput, Activation, Actor
from ddpg_uav.errors import ConfigError

__all__ = ["MembersMetrics", "Members", "stack_batches", "unsupported_options"]

BatchT = TypeVar("BatchT", ReplayBatch, NStepReplayBatch)

# (option, whether the config sets it, why members do not take it): the single agent's options that the batched
# update does not implement; each one's extra terms or kernels would need a batched counterpart.
_UNSUPPORTED: tuple[tuple[str, Callable[[AgentConfig], bool], str], ...] = (
    ("batch_norm", lambda c: bool(c.batch_norm), "=true (batch statistics per member)"),
    ("extras.smooth_spatial", lambda c: c.extras.smooth_spatial > 0, " > 0 (CAPS's spatial term)"),
    ("precision", lambda c: str(getattr(c.precision, "value", c.precision)) != "float32", "=bfloat16"),
    ("extras.symmetric_actor", lambda c: bool(c.extras.symmetric_actor), "=true"),
    ("extras.target_noise", lambda c: c.extras.target_noise > 0, " > 0 (TD3 target smoothing)"),
    ("extras.action_l2", lambda c: c.extras.action_l2 > 0, " > 0"),
    ("extras.preactivation_l2", lambda c: c.extras.preactivation_l2 > 0, " > 0"),
)


def unsupported_options(config: AgentConfig) -> list[str]:
    """The options of ``config`` that members side by side do not support, as "agent.<key><setting>" phrases."""
    return [f"agent.{key}{why}" for key, sets, why in _UNSUPPORTED if sets(config)]


def _check_supported(config: AgentConfig) -> None:
    config.validate()
    refused = unsupported_options(config)
    if refused:
        raise ConfigError(
            f"seeds side by side (several members in one process) do not support {', '.join(refused)}: "
            "train those seeds one process each"
        )


def stack_batches(batches: Sequence[BatchT]) -> BatchT:
    """One batch of the members' minibatches, each field stacked on a new leading member axis: (B, ...) -> (N, B, ...).
    All of one kind (``ReplayBatch`` or ``NStepReplayBatch``) and one batch size."""
    if not batches:
        raise ValueError("stack_batches needs at least one batch")
    kind = type(batches[0])
    if any(type(b) is not kind for b in batches):
        raise ValueError("stack_batches needs batches of one kind (all one-step or all n-step)")
    return kind(*(torch.stack(fields) for fields in zip(*batches)))


class MembersMetrics(NamedTuple):
    """One ``Members.update``'s metrics: ``members`` the indices updated, each field a detached (n,) tensor with
    one entry per index, in that order (read them every K steps to avoid a host sync)."""

    members: tuple[int, ...]
    critic_loss: Tensor
    actor_loss: Tensor
    q_mean: Tensor

    def of(self, member: int) -> UpdateMetrics:
        """Member ``member``'s metrics, as a single ``DDPG.update`` returns them (0-d tensors)."""
        i = self.members.index(member)
        return UpdateMetrics(self.critic_loss[i], self.actor_loss[i], self.q_mean[i])


def _stacked(modules: Sequence[torch.nn.Module], device: torch.device) -> list[Tensor]:
    """The modules' parameters stacked on a new leading member axis, in ``parameters()`` order (fresh tensors)."""
    per_module = [list(m.parameters()) for m in modules]
    return [torch.stack([p.detach() for p in same]).to(device) for same in zip(*per_module)]


def _cloned(obj: Any) -> Any:
    """A deep copy of a state dict's tensors: containers rebuilt as their own type (a module's ``OrderedDict`` with
    its ``_metadata``), plain values shared."""
    if isinstance(obj, Tensor):
        return obj.detach().clone()
    if isinstance(obj, dict):
        out = copy.copy(obj)
        for key, value in obj.items():
            out[key] = _cloned(value)
        return out
    if isinstance(obj, (list, tuple)):
        return type(obj)(_cloned(v) for v in obj)
    return obj


def _clip_per_member_(grads: Sequence[Tensor], max_norm: float) -> None:
    """Scale each member's gradients (its slice of every stacked tensor) in place to a total 2-norm of at most
    ``max_norm``: ``DDPG``'s clip (``clip_grad_norm_``'s maths) for every member at once."""
    norms = torch.stack([torch.linalg.vector_norm(g.flatten(1), dim=1) for g in grads])  # (tensors, members)
    total = torch.linalg.vector_norm(norms, dim=0)
    scale = torch.clamp(max_norm / (total + 1e-6), max=1.0)
    for g in grads:
        g.mul_(scale.view(-1, *([1] * (g.dim() - 1))))


class _MemberAdam:
    """Adam of one network for every member: the moments stacked as the parameters are, one step count per member.

    Built from the members' own ``torch.optim.Adam`` (fused, as ``DDPG`` makes it), whose hyperparameters all
    members share. ``step`` runs ``torch._fused_adam_``, the kernel of the single agent's Adam step: over the
    stacked tensors when every member steps and all share one step count, else over the stepping members' slices.
    """

    def __init__(self, params: list[Tensor], optimizers: Sequence[torch.optim.Optimizer]) -> None:
        group = optimizers[0].param_groups[0]
        if not group.get("fused"):
            raise ConfigError("seeds side by side need fused Adam (torch >= 2.4), which this torch does not offer")
        self.hyper = {key: group[key] for key in ("lr", "betas", "eps", "weight_decay")}
        self.params = params
        states = [[opt.state[p] for p in opt.param_groups[0]["params"]] for opt in optimizers]
        self.exp_avgs = [torch.stack([s[i]["exp_avg"] for s in states]).to(p.device) for i, p in enumerate(params)]
        self.exp_avg_sqs = [
            torch.stack([s[i]["exp_avg_sq"] for s in states]).to(p.device) for i, p in enumerate(params)
        ]
        self.steps = [_step_count(s) for s in states]  # per member, the authority; `counts` mirrors it
        self.counts = torch.tensor(self.steps, dtype=torch.float32, device=params[0].device)
        self._slices: dict[tuple[int, ...], tuple[list[Tensor], ...]] = {}

    @torch.no_grad()  # the autograd update steps leaves that require grad
    def step(self, grads: Sequence[Tensor], members: tuple[int, ...], everyone: bool) -> None:
        """One Adam step of ``members`` (every member when ``everyone``), ``grads`` stacked over them in order."""
        # the fused kernel walks memory linearly: autograd's gradient of a transposed weight is a transposed view
        grads = [g.contiguous() for g in grads]
        for k in members:
            self.steps[k] += 1
        if everyone and len(set(self.steps)) == 1:
            self.counts.add_(1)
            lists = (self.params, list(grads), self.exp_avgs, self.exp_avg_sqs, [self.counts[0]] * len(self.params))
        else:
            params, exp_avgs, exp_avg_sqs, steps = self._member_slices(members)
            self.counts.index_add_(
                0, torch.tensor(members, device=self.counts.device), self.counts.new_ones(len(members))
            )
            lists = (
                params,
                [g for stacked_grad in grads for g in stacked_grad.unbind(0)],
                exp_avgs,
                exp_avg_sqs,
                steps,
            )
        beta1, beta2 = self.hyper["betas"]
        torch._fused_adam_(
            lists[0],
            lists[1],
            lists[2],
            lists[3],
            [],
            lists[4],
            amsgrad=False,
            lr=self.hyper["lr"],
            beta1=beta1,
            beta2=beta2,
            weight_decay=self.hyper["weight_decay"],
            eps=self.hyper["eps"],
            maximize=False,
            grad_scale=None,
            found_inf=None,
        )

    def _member_slices(self, members: tuple[int, ...]) -> tuple[list[Tensor], ...]:
        """(parameters, exp_avgs, exp_avg_sqs, steps) as member slices (views), tensor-major; cached per member set."""
        if members not in self._slices:
            self._slices[members] = (
                [p[k] for p in self.params for k in members],
                [m[k] for m in self.exp_avgs for k in members],
                [v[k] for v in self.exp_avg_sqs for k in members],
                [self.counts[k] for _ in self.params for k in members],
            )
        return self._slices[members]

    def write_member(self, k: int, optimizer: torch.optim.Optimizer) -> None:
        """Copy member ``k``'s moments and step count into ``optimizer`` (an Adam over one agent's network)."""
        for i, p in enumerate(optimizer.param_groups[0]["params"]):
            state = optimizer.state[p]
            state["step"].fill_(float(self.steps[k]))
            state["exp_avg"].copy_(self.exp_avgs[i][k])
            state["exp_avg_sq"].copy_(self.exp_avg_sqs[i][k])

    def check_hyperparameters(self, optimizer: torch.optim.Optimizer) -> None:
        """ValueError (one line) unless ``optimizer``'s Adam hyperparameters are the members'; they are put back to
        the members' either way (``optimizer`` is the template's, whose state_dict must keep them)."""
        group = optimizer.param_groups[0]
        differ = [(key, group[key], value) for key, value in self.hyper.items() if _plain(group[key]) != _plain(value)]
        group.update(self.hyper)
        if differ:
            key, theirs, ours = differ[0]
            raise ValueError(f"the member checkpoint's Adam has {key} {theirs}, the members' Adam {ours}")

    def read_member(self, k: int, optimizer: torch.optim.Optimizer) -> None:
        """Member ``k``'s moments and step count from ``optimizer`` (an Adam over one agent's network)."""
        states = [optimizer.state[p] for p in optimizer.param_groups[0]["params"]]
        steps = _step_count(states)
        for i, state in enumerate(states):
            self.exp_avgs[i][k].copy_(state["exp_avg"])
            self.exp_avg_sqs[i][k].copy_(state["exp_avg_sq"])
        self.steps[k] = steps
        self.counts[k] = float(steps)


def _plain(value: Any) -> Any:
    """A hyperparameter as compared: betas as a tuple whether saved as a list or a tuple."""
    return tuple(value) if isinstance(value, (list, tuple)) else value


def _step_count(states: Sequence[dict[str, Any]]) -> int:
    """The one step count of an Adam whose parameters have all taken the same steps (as DDPG's always have)."""
    counts = {int(round(float(s["step"]))) for s in states}
    if len(counts) != 1:
        raise ValueError(f"an agent's Adam state must have one step count for all its parameters, got {sorted(counts)}")
    return counts.pop()


class _Nets(NamedTuple):
    """The networks an update works on: the stacked tensors themselves, or the stepping members' gathered copies."""

    actor: list[Tensor]
    critic: list[Tensor]
    actor_target: list[Tensor]
    critic_target: list[Tensor]


class Members:
    """N independent DDPG agents (the members) updated side by side; member k is ``DDPG(..., seed=seeds[k])``.

    Shapes: ``act`` takes observations (N, B, obs_dim) and returns actions (N, B, action_dim); ``update`` takes a
    batch whose fields are stacked over the active members, (n, B, ...) with n = ``len(members.active)`` in
    ``members.active`` order (``stack_batches``), and returns ``MembersMetrics`` of (n,) tensors.

    Args:
        obs_dim, action_dim, config, device: as ``DDPG``'s, shared by every member.
        seeds: one ``DDPG`` seed per member (an int or a CPU generator each), in member order.

    ``actor``, ``critic``, ``actor_target``, ``critic_target`` are the stacked parameters (lists in
    ``parameters()`` order, each (N, ...)), to read; a member's state goes in and out through
    ``load_member_state_dict`` / ``member_state_dict``.
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        config: AgentConfig,
        device: torch.device | str,
        seeds: Sequence[int | torch.Generator],
    ) -> None:
        _check_supported(config)
        if len(seeds) < 1:
            raise ValueError("members need at least one seed")
        self._setup([DDPG(obs_dim, action_dim, config, device, seed) for seed in seeds])

    @classmethod
    def from_agents(cls, agents: Sequence[DDPG]) -> Members:
        """Members whose member k starts as ``agents[k]`` is now (weights, targets, optimizer states); the agents
        must share dims, device and config, and are not used afterwards (nothing is shared with them)."""
        if len(agents) < 1:
            raise ValueError("members need at least one agent")
        _check_supported(agents[0].config)
        first = agents[0]
        for k, agent in enumerate(agents):
            if (agent.obs_dim, agent.action_dim, agent.device, agent.config) != (
                first.obs_dim,
                first.action_dim,
                first.device,
                first.config,
            ):
                raise ValueError(f"member {k}'s agent differs from member 0's in its dims, device or config")
        members = cls.__new__(cls)
        members._setup(agents)
        return members

    def _setup(self, agents: Sequence[DDPG]) -> None:
        first = agents[0]
        self.config, self.device = first.config, first.device
        self.obs_dim, self.action_dim = first.obs_dim, first.action_dim
        self.num_members = len(agents)
        self.gamma, self.tau, self.max_grad_norm = first.gamma, first.tau, first.max_grad_norm
        self._activation = Activation(self.config.activation)
        self._action_layer = 0 if ActionInput(self.config.action_input) is ActionInput.FIRST else 1
        # By hand where the hand-derived passes cover the networks and agent.gradients allows, as DDPG decides;
        # CAPS's temporal term through autograd, as DDPG's gradients=auto takes it.
        self._temporal = float(self.config.extras.smooth_temporal)
        self._manual = self.config.uses_manual_gradients() and self._activation.value in stacked.HAND_DERIVED
        self._manual = self._manual and self._temporal == 0
        self.actor = _stacked([a.actor for a in agents], self.device)
        self.critic = _stacked([a.critic for a in agents], self.device)
        self.actor_target = _stacked([a.actor_target for a in agents], self.device)
        self.critic_target = _stacked([a.critic_target for a in agents], self.device)
        if not self._manual:
            for p in self.actor + self.critic:
                p.requires_grad_(True)
        self._actor_adam = _MemberAdam(self.actor, [a.actor_optimizer for a in agents])
        self._critic_adam = _MemberAdam(self.critic, [a.critic_optimizer for a in agents])
        # A private agent whose state_dict() gives a member's checkpoint its exact layout (member_state_dict).
        self._template = DDPG(self.obs_dim, self.action_dim, self.config, self.device, 0)
        self._active = [True] * self.num_members
        self._target_slices: dict[tuple[int, ...], tuple[list[Tensor], list[Tensor]]] = {}
        self._index = torch.arange(self.num_members, device=self.device)

    # ------------------------------------------------------------------ which members learn
    @property
    def active(self) -> tuple[int, ...]:
        """The indices of the members that ``update`` steps, ascending."""
        return tuple(k for k, on in enumerate(self._active) if on)

    def set_active(self, members: Iterable[int]) -> None:
        """Only ``members`` learn from now on: a stopped member's weights, targets, moments and step stay put and
        its rows leave the batch (``update``'s batch is stacked over ``active``)."""
        chosen = {self._member(k) for k in members}
        self._active = [k in chosen for k in range(self.num_members)]
        self._index = torch.tensor(self.active, device=self.device, dtype=torch.long)

    def _member(self, k: int) -> int:
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= k < self.num_members:
            raise ValueError(f"member must be an int in [0, {self.num_members}), got {k!r}")
        return int(k)

    # ------------------------------------------------------------------ acting (eq. 24 / 25)
    @torch.no_grad()
    def act(self, obs: np.ndarray | Tensor) -> np.ndarray:
        """mu(s) of every member, (N, B, obs_dim) -> (N, B, action_dim) float32 in [-1, 1] (eq. 25; row k is member
        k's batch); (N, obs_dim) -> (N, action_dim)."""
        x = torch.as_tensor(obs, dtype=torch.float32, device=self.device)
        single = x.ndim == 2
        if single:
            x = x.unsqueeze(1)
        if x.ndim != 3 or x.shape[0] != self.num_members or x.shape[2] != self.obs_dim:
            raise ValueError(
                f"obs must have shape ({self.num_members}, B, {self.obs_dim}) or ({self.num_members}, "
                f"{self.obs_dim}), got {tuple(x.shape)}"
            )
        out = stacked.actor_forward(self.actor, x, self._activation, True).action.cpu().numpy()
        return out[:, 0] if single else out

    def member_actor(self, k: int) -> Actor:
        """A new ``Actor`` module holding member ``k``'s current actor (for a policy, an evaluation, an export)."""
        self._write_member(self._member(k))
        return copy.deepcopy(self._template.actor)

    # ------------------------------------------------------------------ learning (eqs. 18, 21, 23)
    def update(self, batch: ReplayBatch | NStepReplayBatch) -> MembersMetrics:
        """One gradient step of every active member: critic (eq. 18), then actor (eq. 21) through the critic just
        stepped, then the soft target update (eq. 23), as ``DDPG.update`` does for one agent. ``batch``'s fields
        are stacked over ``active``: observations (n, B, obs_dim), actions (n, B, A), rewards and terminations
        (n, B); an n-step batch's bootstrap observations (n, B, obs_dim) and discounts (n, B) too."""
        members = self.active
        if not members:
            raise ValueError("no active member to update (set_active)")
        obs = batch[0]
        if obs.ndim != 3 or obs.shape[0] != len(members) or obs.shape[2] != self.obs_dim:
            raise ValueError(
                f"batch observations must have shape ({len(members)}, B, {self.obs_dim}) (the active members "
                f"{list(members)}), got {tuple(obs.shape)}"
            )
        everyone = len(members) == self.num_members
        nets = self._nets(everyone)
        if self._manual:
            c_loss, a_loss, q_mean = self._update_manual(batch, nets, members, everyone)
        else:
            c_loss, a_loss, q_mean = self._update_autograd(batch, nets, members, everyone)
        self._soft_update(members, everyone)
        return MembersMetrics(members, c_loss, a_loss, q_mean)

    def _nets(self, everyone: bool) -> _Nets:
        """The stacked tensors when every member steps; else the active members' gathered copies (leaves that
        autograd differentiates when the gradients are its)."""
        if everyone:
            return _Nets(self.actor, self.critic, self.actor_target, self.critic_target)
        return _Nets(*(self._gathered(net) for net in (self.actor, self.critic, self.actor_target, self.critic_target)))

    @torch.no_grad()
    def _gathered(self, params: list[Tensor]) -> list[Tensor]:
        return [p.index_select(0, self._index).requires_grad_(p.requires_grad) for p in params]

    def _targets(self, batch: ReplayBatch | NStepReplayBatch, nets: _Nets) -> Tensor:
        """Eq. (18)'s target y of every member (``td_target``, per member: its own target networks)."""
        boot_obs, discounts = (
            (batch.bootstrap_observations, batch.discounts)
            if isinstance(batch, NStepReplayBatch)
            else (batch.next_observations, None)
        )
        act, k = self._activation, self._action_layer
        return td_target(
            batch.rewards,
            batch.terminations,
            boot_obs,
            lambda o: stacked.actor_forward(nets.actor_target, o, act, True).action,
            lambda o, a: stacked.critic_forward(nets.critic_target, o, a, k, act, True).q,
            self.gamma,
            discounts,
        )

    def _step(self, adam: _MemberAdam, grads: Sequence[Tensor], members: tuple[int, ...], everyone: bool) -> None:
        if self.max_grad_norm is not None:
            _clip_per_member_(grads, self.max_grad_norm)
        adam.step(grads, members, everyone)

    @torch.no_grad()
    def _update_manual(
        self, batch: ReplayBatch | NStepReplayBatch, nets: _Nets, members: tuple[int, ...], everyone: bool
    ) -> tuple[Tensor, Tensor, Tensor]:
        """``update`` with the hand-derived batched gradients (``stacked.py``): nothing recorded for autograd."""
        obs, actions = batch.observations, batch.actions
        n = obs.shape[1]
        act, k = self._activation, self._action_layer
        # Critic, eq. (18): d/dQ of mean (Q - y)^2 is 2 (Q - y) / B, per member.
        y = self._targets(batch, nets)
        fwd = stacked.critic_forward(nets.critic, obs, actions, k, act, True)
        error = fwd.q - y
        c_loss = error.square().mean(1)
        self._step(
            self._critic_adam, stacked.critic_backward(nets.critic, fwd, error.mul_(2.0 / n), k, act), members, everyone
        )
        critic = nets.critic if everyone else self._gathered(self.critic)  # the critic just stepped

        # Actor, eq. (21): d/dQ of -mean Q(s, mu(s)) is -1 / B; back through the critic to a, then the actor.
        pi = stacked.actor_forward(nets.actor, obs, act, True)
        q_pi = stacked.critic_forward(critic, obs, pi.action, k, act, True)
        grad_q = q_pi.q.new_full(q_pi.q.shape, -1.0 / n)
        grad_action = stacked.critic_action_grad(critic, q_pi, grad_q, k, act, self.action_dim)
        self._step(self._actor_adam, stacked.actor_backward(nets.actor, pi, grad_action, act), members, everyone)
        return c_loss, q_pi.q.mean(1).neg(), fwd.q.mean(1)

    def _update_autograd(
        self, batch: ReplayBatch | NStepReplayBatch, nets: _Nets, members: tuple[int, ...], everyone: bool
    ) -> tuple[Tensor, Tensor, Tensor]:
        """``update`` with autograd's gradients through the batched forward (any activation). The members' losses
        are summed before differentiating: member k's parameters see member k's loss only."""
        obs, actions = batch.observations, batch.actions
        act, k = self._activation, self._action_layer
        y = self._targets(batch, nets)
        q = stacked.critic_forward(nets.critic, obs, actions, k, act, False).q
        c_loss = (q - y).square().mean(1)
        c_grads = torch.autograd.grad(c_loss.sum(), nets.critic)
        self._step(self._critic_adam, c_grads, members, everyone)
        critic = nets.critic if everyone else self._gathered(self.critic)

        # Asking for the actor's gradients only: the critic's weight gradients are never computed.
        pi = stacked.actor_forward(nets.actor, obs, act, False).action
        a_loss = stacked.critic_forward(critic, obs, pi, k, act, False).q.mean(1).neg()
        total = a_loss.sum()
        if self._temporal > 0:  # CAPS: + lambda_T mean ||mu(s) - mu(s')|| per member; the logged loss stays eq. (21)'s
            pi_next = stacked.actor_forward(nets.actor, batch.next_observations, act, False).action
            total = total + self._temporal * torch.linalg.vector_norm(pi - pi_next, dim=-1).mean(1).sum()
        a_grads = torch.autograd.grad(total, nets.actor)
        self._step(self._actor_adam, a_grads, members, everyone)
        return c_loss.detach(), a_loss.detach(), q.detach().mean(1)

    @torch.no_grad()
    def _soft_update(self, members: tuple[int, ...], everyone: bool) -> None:
        """Eq. (23) for the stepping members only: theta' <- lerp(theta', theta, tau), member by member."""
        if everyone:
            dst, src = self.actor_target + self.critic_target, self.actor + self.critic
        else:
            if members not in self._target_slices:
                pairs = zip(self.actor_target + self.critic_target, self.actor + self.critic)
                views = [(d[k], s[k]) for d, s in pairs for k in members]
                self._target_slices[members] = ([d for d, _ in views], [s for _, s in views])
            dst, src = self._target_slices[members]
        torch._foreach_lerp_(dst, src, self.tau)

    # ------------------------------------------------------------------ checkpoints
    def _template_pairs(self) -> Iterator[tuple[torch.Tensor, torch.Tensor]]:
        """(template agent's parameter, the members' stacked parameter) of the four networks, in order."""
        t = self._template
        for module, member_params in (
            (t.actor, self.actor),
            (t.critic, self.critic),
            (t.actor_target, self.actor_target),
            (t.critic_target, self.critic_target),
        ):
            yield from zip(module.parameters(), member_params)

    @torch.no_grad()
    def _write_member(self, k: int) -> None:
        """Member ``k``'s networks, targets and Adam states into the private template agent."""
        t = self._template
        for p, s in self._template_pairs():
            p.copy_(s[k])
        self._actor_adam.write_member(k, t.actor_optimizer)
        self._critic_adam.write_member(k, t.critic_optimizer)

    def member_state_dict(self, k: int) -> dict[str, Any]:
        """Member ``k``'s state in exactly the layout of ``DDPG.state_dict()`` (fresh tensors): a single run's agent
        checkpoint, loadable by ``DDPG.load_state_dict`` and by ``load_member_state_dict``."""
        self._write_member(self._member(k))
        return _cloned(self._template.state_dict())

    @torch.no_grad()
    def load_member_state_dict(self, k: int, state: dict[str, Any]) -> None:
        """Member ``k`` becomes the agent of ``state`` (a ``DDPG.state_dict()`` or ``member_state_dict``), whose dims
        and Adam hyperparameters must be the members'; a restart loads a fresh agent's state here. On a ValueError
        member ``k`` is unchanged."""
        k = self._member(k)
        t = self._template
        t.load_state_dict(state)  # checks the dims and the tensors' shapes
        self._actor_adam.check_hyperparameters(t.actor_optimizer)
        self._critic_adam.check_hyperparameters(t.critic_optimizer)
        for p, s in self._template_pairs():
            s[k].copy_(p)
        self._actor_adam.read_member(k, t.actor_optimizer)
        self._critic_adam.read_member(k, t.critic_optimizer)

    def state_dict(self) -> dict[str, Any]:
        """Every member's ``member_state_dict`` and which members are active: tensors and plain data only."""
        return {
            "obs_dim": self.obs_dim,
            "action_dim": self.action_dim,
            "num_members": self.num_members,
            "active": list(self.active),
            "members": [self.member_state_dict(k) for k in range(self.num_members)],
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a ``state_dict()`` of members built with the same number of members, dims and config."""
        if int(state["num_members"]) != self.num_members or len(state["members"]) != self.num_members:
            raise ValueError(f"checkpoint must hold {self.num_members} members, got {state['num_members']}")
        for k, member in enumerate(state["members"]):
            self.load_member_state_dict(k, member)
        self.set_active(int(k) for k in state["active"])
