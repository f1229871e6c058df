"""DDPG's hyperparameters (``AgentConfig``, the Hydra schema of the ``agent`` group) and the choices they name.

The paper fixes none of them (PAPER-NOTES, "What the paper leaves open"); the defaults and their sources are in
``AgentConfig``'s docstring. ``resolve_device`` reads the run's ``device`` key. ``ddpg.py`` re-exports every name
here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, Optional

import torch

from ddpg_uav.agent.fast import manual_grad
from ddpg_uav.agent.networks import ActionInput, Activation

__all__ = ["AgentConfig", "GradientMode", "NoiseKind", "Precision", "ResearchExtras", "resolve_device"]


class NoiseKind(str, Enum):
    """Exploration noise of eq. (24): the paper's Ornstein-Uhlenbeck process, or plain Gaussian."""

    OU = "ou"
    GAUSSIAN = "gaussian"
    ou = "ou"  # lower-case aliases for OmegaConf, see networks.Activation
    gaussian = "gaussian"


class GradientMode(str, Enum):
    """How ``DDPG.update`` gets its gradients: the hand-derived passes of ``fast/manual_grad.py`` (MANUAL), autograd
    (AUTOGRAD), or AUTO = manual wherever it covers the networks (no batch norm, ReLU or tanh) and the actor loss
    has no CAPS term, else autograd. Both give the same gradients (bit for bit on this CPU without the CAPS terms,
    to float32 rounding with them: tests/test_manual_grad.py; to float32 rounding too for the layers that
    ``agent.onednn_min_width`` sends to oneDNN, tests/test_products.py); manual is faster."""

    AUTO = "auto"
    MANUAL = "manual"
    AUTOGRAD = "autograd"
    auto = "auto"  # lower-case aliases for OmegaConf, see networks.Activation
    manual = "manual"
    autograd = "autograd"


class Precision(str, Enum):
    """The arithmetic of ``DDPG.update``'s matrix products (``agent.precision``).

    FLOAT32 (default): everything in float32, the published results. BFLOAT16: the networks' forward and
    backward products under ``torch.autocast(dtype=bfloat16)`` (one context per gradient computation), with
    float32 master weights, Adam state, target networks, TD target and losses; acting, evaluation and export stay
    float32. Pays on CPUs with native bfloat16 matrix units (AVX512-BF16 / AMX) and on CUDA; elsewhere it is
    slower. It kept the attitude task's five seeds and lost two of the position task's five at [64, 64], one at
    [256, 256] (docs/performance.md, "Precision").
    """

    FLOAT32 = "float32"
    BFLOAT16 = "bfloat16"
    float32 = "float32"  # lower-case aliases for OmegaConf, see networks.Activation
    bfloat16 = "bfloat16"


def _default_hidden_sizes() -> list[int]:
    return [256, 256]


# Typing note: Optional[...] and List[...] rather than `X | None` / `list[int]`, because OmegaConf 2.3 reads
# this dataclass as a structured-config schema and does not understand PEP 604 unions.
def _bad(key: str, allowed: str, value: object) -> ValueError:
    return ValueError(f"agent.{key} must be {allowed}, got {value!r}")


def _finite(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


@dataclass
class ResearchExtras:
    """The research extras beyond the paper's DDPG (``extras.py``, ``nstep.py``, ``networks.Actor``'s mirror), the
    ``agent.extras`` group; each is off by default, so ``ResearchExtras()`` is the paper's DDPG. The flat keys they
    had before the group (``agent.n_steps``, ...) stay aliases (``ddpg_uav.config.EXTRAS_ALIASES``).

      smooth_temporal  0.0         CAPS lambda_T (Mysore et al. 2021): the actor loss gains
                                   lambda_T * mean ||mu(s) - mu(s')||, s' the stored next state.
      smooth_spatial   0.0         CAPS lambda_S: + lambda_S * mean ||mu(s) - mu(s + eps)||, eps ~ N(0, sigma^2).
      smooth_sigma     0.05        sigma of that perturbation, in normalised observation units.
                                   Either term > 0 takes the autograd path under ``agent.gradients=auto`` (the
                                   published CAPS runs' gradients, bit for bit); ``agent.gradients=manual`` takes
                                   them by hand, the same to float32 rounding.
      target_noise     0.0         TD3's target policy smoothing (Fujimoto et al. 2018): eq. (18)'s mu'(s')
                                   gains clip(N(0, target_noise^2), +-target_noise_clip), the sum clipped to
                                   [-1, 1]; 0 = off (DDPG). Fujimoto et al. use 0.2.
      target_noise_clip 0.5        the clip c of that noise (Fujimoto et al.: 0.5).
      action_l2        0.0         the actor loss gains action_l2 * mean(mu(s)^2) (the action penalty of
                                   OpenAI Baselines' HER DDPG, Andrychowicz et al. 2017, who use 1.0): a pull
                                   towards 0 straight into the actor where the critic's action gradient is
                                   weak; the critic and the env's reward are untouched. 0 = off.
      preactivation_l2 0.0         the actor loss gains preactivation_l2 * mean_batch sum_entries z(s)^2, z the
                                   actor's output before its tanh (rlkit's DDPG ``policy_pre_activation_weight``):
                                   where the tanh saturates, its slope ~ 0 hides the action from eq. (21)'s
                                   gradient and from CAPS's terms, and this pull keeps them reaching the actor;
                                   the critic and the env's reward are untouched. 0 = off; > 0 takes the
                                   autograd path.
      preactivation_bound 0.0      the pull counts only the part of abs(z) beyond this bound,
                                   max(abs(z) - bound, 0)^2 (0: rlkit's z^2), so that a command short of
                                   tanh(bound) is not pulled at all.
      symmetric_actor  False       the actor mirror-symmetric by construction under the task's left-right
                                   mirror (``networks.Actor``'s ``mirror``: mu(S s) = A mu(s) exactly, so an
                                   aircraft on the line of sight is commanded exactly 0); needs a task with a
                                   mirror (the UAV tasks) and takes the autograd path.
      n_steps          1           n-step returns (``nstep.py``; Stable-Baselines3's ``n_steps``, D4PG's n):
                                   eq. (18)'s target sums the next n rewards and bootstraps n decisions on,
                                   y = sum_{k<n} gamma^k r_{t+k} + gamma^n (1 - d) Q'(s_{t+n}, mu'(s_{t+n})),
                                   fewer at an episode's end. 1 = DDPG's one-step target.
    """

    smooth_temporal: float = 0.0
    smooth_spatial: float = 0.0
    smooth_sigma: float = 0.05
    target_noise: float = 0.0
    target_noise_clip: float = 0.5
    action_l2: float = 0.0
    preactivation_l2: float = 0.0
    preactivation_bound: float = 0.0
    symmetric_actor: bool = False
    n_steps: int = 1

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ValueError("agent.extras.<key> must be <range>, got <value>") on the first bad field."""
        _check_extras(self)

    def smoothing(self) -> bool:
        """Whether the actor loss carries a CAPS smoothness term."""
        return self.smooth_temporal > 0 or self.smooth_spatial > 0


def _check_extras(extras: Any) -> None:
    """:meth:`ResearchExtras.validate` as a plain function, so that it works on a composed DictConfig too."""
    if not isinstance(extras.symmetric_actor, bool):
        raise _bad("extras.symmetric_actor", "a bool", extras.symmetric_actor)

    def count(v: Any) -> bool:
        return not isinstance(v, bool) and isinstance(v, int) and v >= 1

    rules: list[tuple[str, Callable[[Any], bool], str]] = [
        ("smooth_temporal", lambda v: _finite(v) and v >= 0, ">= 0"),
        ("smooth_spatial", lambda v: _finite(v) and v >= 0, ">= 0"),
        ("smooth_sigma", lambda v: _finite(v) and v > 0, "> 0"),
        ("target_noise", lambda v: _finite(v) and v >= 0, ">= 0"),
        ("target_noise_clip", lambda v: _finite(v) and v > 0, "> 0"),
        ("action_l2", lambda v: _finite(v) and v >= 0, ">= 0"),
        ("preactivation_l2", lambda v: _finite(v) and v >= 0, ">= 0"),
        ("preactivation_bound", lambda v: _finite(v) and v >= 0, ">= 0"),
        ("n_steps", count, "an int >= 1"),
    ]
    for key, ok, allowed in rules:
        if not ok(getattr(extras, key)):
            raise _bad(f"extras.{key}", allowed, getattr(extras, key))
    if extras.preactivation_bound > 0 and not extras.preactivation_l2 > 0:
        raise _bad(
            "extras.preactivation_bound",
            "0 unless agent.extras.preactivation_l2 > 0 (it bounds that pull)",
            extras.preactivation_bound,
        )


@dataclass
class AgentConfig:
    """DDPG hyperparameters; a plain dataclass that doubles as the Hydra schema of the `agent` group.

    The paper gives none of these (PAPER-NOTES, "What the paper leaves open"); defaults follow Lillicrap et al.
    (2015) unless stated:
      hidden_sizes     [256, 256]  hidden widths of actor and critic (the team contract's default).
      activation       relu        hidden nonlinearity (Lillicrap et al.).
      batch_norm       False       BN on the state input and the pre-action layers (the paper names BN among
                                   DDPG's techniques; off by default because our states are already normalised
                                   and BN costs per-op time and couples samples within a batch).
      action_input     first       critic input [s, a] as in the paper's Fig. 7 ("second" = Lillicrap et al.).
      final_layer_init 3e-3        U(-f, f) for both output layers (Lillicrap et al.).
      batch_size       256         minibatch (Lillicrap et al. use 64; 256 is cheap per sample and smoother).
      buffer_size      1_000_000   replay capacity (Lillicrap et al.).
      gamma            0.99        discount (Lillicrap et al.). The composed config sets the UAV tasks'
                                   task.shaping_gamma to this value, and refuses another one under reward=shaped.
      tau              0.005       soft update (Lillicrap et al. use 0.001; 0.005 is TD3/SB3's, faster tracking).
      actor_lr         1e-4        Adam, actor (Lillicrap et al.).
      critic_lr        1e-3        Adam, critic (Lillicrap et al.).
      weight_decay     0.0         L2 on the critic only, as Lillicrap et al. (who use 1e-2; off by default).
      max_grad_norm    None        gradient-norm clipping of both networks; None = off.
      noise            ou          eq. (24)'s OU process.
      noise_sigma      0.2         OU sigma (Lillicrap et al.); stationary std sigma/sqrt(2 theta) = 0.37.
      noise_theta      0.15        OU theta [1/s]: correlation time 1/theta = 6.7 s of a 50 s episode.
      noise_mu         0.0         OU mean.
      noise_dt         None        OU time step [s]; None = the env's decision cycle (0.1 s in the paper).
      gradients        auto        hand-derived gradients where they cover the networks, else autograd
                                   (``GradientMode``; same numbers, fewer operations: docs/performance.md).
      precision        float32     the update's matrix products (``Precision``): float32, or bfloat16 under
                                   autocast with float32 weights, optimizer state, targets and losses.
      onednn_min_width 256         the update's float32 products of every layer whose weight is at least this
                                   wide in both dimensions run through oneDNN instead of torch's own kernels
                                   (MKL in the x86 wheels, on AMD CPUs its AVX2 path: ``fast/products.py``); None =
                                   torch's everywhere. The same maths rounded in another order; acting and
                                   evaluation keep torch's kernels. CPU only, float32 only.
      extras           ResearchExtras()  the research terms beyond the paper's DDPG, all off by default
                                   (``agent.extras.*``: :class:`ResearchExtras`).
    """

    hidden_sizes: list[int] = field(default_factory=_default_hidden_sizes)
    activation: Activation = Activation.RELU
    batch_norm: bool = False
    action_input: ActionInput = ActionInput.FIRST
    final_layer_init: float = 3e-3
    batch_size: int = 256
    buffer_size: int = 1_000_000
    gamma: float = 0.99
    tau: float = 0.005
    actor_lr: float = 1e-4
    critic_lr: float = 1e-3
    weight_decay: float = 0.0
    max_grad_norm: Optional[float] = None
    noise: NoiseKind = NoiseKind.OU
    noise_sigma: float = 0.2
    noise_theta: float = 0.15
    noise_mu: float = 0.0
    noise_dt: Optional[float] = None
    gradients: GradientMode = GradientMode.AUTO
    precision: Precision = Precision.FLOAT32
    onednn_min_width: Optional[int] = 256
    extras: ResearchExtras = field(default_factory=ResearchExtras)

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ValueError("agent.<key> must be <range>, got <value>") on the first bad field.

        Hydra/OmegaConf do not run ``__post_init__`` on a composed config, so the training loop calls this.
        """
        try:
            hs = None if isinstance(self.hidden_sizes, str) else list(self.hidden_sizes)
        except TypeError:
            hs = None
        if not hs or any(isinstance(h, bool) or not isinstance(h, int) or h < 1 for h in hs):
            raise _bad("hidden_sizes", "a non-empty list of positive ints", self.hidden_sizes)
        for key, enum in (
            ("activation", Activation),
            ("action_input", ActionInput),
            ("noise", NoiseKind),
            ("gradients", GradientMode),
            ("precision", Precision),
        ):
            try:
                enum(getattr(self, key))
            except ValueError:
                raise _bad(key, f"one of {[e.value for e in enum]}", getattr(self, key)) from None
        if not isinstance(self.batch_norm, bool):
            raise _bad("batch_norm", "a bool", self.batch_norm)
        for key, ok, allowed in _value_rules(self):
            if not ok(getattr(self, key)):
                raise _bad(key, allowed, getattr(self, key))
        _check_extras(self.extras)
        why_not = self._manual_unsupported_reason()
        if GradientMode(self.gradients) is GradientMode.MANUAL and why_not is not None:
            raise _bad("gradients", f"'auto' or 'autograd' with {why_not}", self.gradients)

    def smoothing(self) -> bool:
        """Whether the actor loss carries a CAPS smoothness term."""
        return ResearchExtras.smoothing(self.extras)

    def _manual_unsupported_reason(self) -> Optional[str]:
        if self.extras.symmetric_actor:
            return "agent.extras.symmetric_actor=true (the hand-derived passes cover the plain actor)"
        if self.extras.preactivation_l2 > 0:
            return "agent.extras.preactivation_l2 > 0 (the hand-derived passes keep the action, not its preactivation)"
        return manual_grad.unsupported_reason(self.activation, self.batch_norm)

    def uses_manual_gradients(self) -> bool:
        """Whether ``DDPG.update`` takes the hand-derived path for this configuration. ``auto`` leaves the CAPS
        terms to autograd, whose gradients the published CAPS runs were trained on, bit for bit; ``manual``
        takes them by hand (the same to float32 rounding, fewer operations)."""
        mode = GradientMode(self.gradients)
        if mode is GradientMode.AUTOGRAD or self._manual_unsupported_reason() is not None:
            return False
        return mode is GradientMode.MANUAL or not self.smoothing()


def _value_rules(cfg: AgentConfig) -> list[tuple[str, Callable[[Any], bool], str]]:
    """(key, test, allowed range) of every numeric field, in the order :meth:`AgentConfig.validate` checks them;
    a plain function, so that validate() works on a composed DictConfig too."""

    def count(v: Any) -> bool:
        return not isinstance(v, bool) and isinstance(v, int) and v >= 1

    def optional_positive(v: Any) -> bool:
        return v is None or (_finite(v) and v > 0)

    dt = cfg.noise_dt if optional_positive(cfg.noise_dt) else None
    return [
        ("final_layer_init", lambda v: _finite(v) and v >= 0, ">= 0"),
        ("batch_size", count, "an int >= 1"),
        ("buffer_size", count, "an int >= 1"),
        ("batch_size", lambda v: v <= cfg.buffer_size, f"<= agent.buffer_size ({cfg.buffer_size})"),
        ("gamma", lambda v: _finite(v) and 0.0 <= v <= 1.0, "in [0, 1]"),
        ("tau", lambda v: _finite(v) and 0.0 < v <= 1.0, "in (0, 1]"),
        ("actor_lr", lambda v: _finite(v) and v > 0, "> 0"),
        ("critic_lr", lambda v: _finite(v) and v > 0, "> 0"),
        ("weight_decay", lambda v: _finite(v) and v >= 0, ">= 0"),
        ("max_grad_norm", optional_positive, "> 0 or null"),
        ("onednn_min_width", lambda v: v is None or count(v), "an int >= 1 or null"),
        ("noise_sigma", lambda v: _finite(v) and v >= 0, ">= 0"),
        ("noise_theta", lambda v: _finite(v) and v > 0, "> 0"),
        ("noise_mu", _finite, "finite"),
        ("noise_dt", optional_positive, "> 0 or null"),
        ("noise_theta", lambda v: dt is None or v * dt < 2.0, f"< 2 / agent.noise_dt ({2.0 / dt if dt else None})"),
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
