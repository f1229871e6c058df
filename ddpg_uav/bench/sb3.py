"""Stable-Baselines3 DDPG on ``UAVPosition-v0``: the reference the training benchmark compares against.

Run as its own process (the benchmark times whole processes, import and start-up included)::

    python -m ddpg_uav.bench.sb3 --steps 20000 --hidden 64 64 --learning-starts 1000 --noise-sigma 0.1

One env (``gymnasium.make``; SB3 wraps it in ``Monitor`` + ``DummyVecEnv`` itself), CPU, Gaussian action noise
(``NormalActionNoise``), one gradient step per env step. Every ``--log-every`` steps it prints a line in the
format ``ddpg_uav.cli.train`` prints with ``train.progress=false`` (``step S/T | ... | success R``), where R is the
rolling success rate of the last ``--window`` training episodes (``info["success"]`` at each episode's end),
so that the benchmark reads both programs' progress the same way. ``stable-baselines3`` is a ``bench`` extra,
never a runtime dependency: this module imports it only when run.
"""

from __future__ import annotations

import argparse
from collections import deque
from collections.abc import Sequence
from typing import Any

__all__ = ["build_model", "main"]


def build_model(
    hidden: Sequence[int],
    learning_starts: int,
    noise_sigma: float,
    seed: int,
    batch_size: int = 256,
    learning_rate: float = 1e-3,
    tau: float = 0.005,
    gamma: float = 0.99,
    buffer_size: int = 1_000_000,
) -> Any:
    """SB3 ``DDPG("MlpPolicy")`` on one ``UAVPosition-v0`` env with the given settings (SB3 defaults otherwise:
    train_freq 1, gradient_steps 1, one learning rate for actor and critic, [s, a] critic input)."""
    import gymnasium as gym
    import numpy as np
    from stable_baselines3 import DDPG
    from stable_baselines3.common.noise import NormalActionNoise

    import ddpg_uav  # noqa: F401  (registers the envs)

    env = gym.make("UAVPosition-v0")
    action_dim = int(np.prod(env.action_space.shape))
    noise = NormalActionNoise(np.zeros(action_dim), noise_sigma * np.ones(action_dim))
    return DDPG(
        "MlpPolicy",
        env,
        learning_rate=learning_rate,
        buffer_size=buffer_size,
        learning_starts=learning_starts,
        batch_size=batch_size,
        tau=tau,
        gamma=gamma,
        train_freq=1,
        gradient_steps=1,
        action_noise=noise,
        policy_kwargs={"net_arch": list(hidden)},
        seed=seed,
        device="cpu",
        verbose=0,
    )


def _progress_callback(total: int, log_every: int, window: int) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class _Progress(BaseCallback):
        """Rolling training success over the last ``window`` episodes, printed every ``log_every`` steps."""

        def __init__(self) -> None:
            super().__init__()
            self.recent: deque[bool] = deque(maxlen=window)
            self.next_log = log_every

        def _on_step(self) -> bool:
            for done, info in zip(self.locals["dones"], self.locals["infos"]):
                if done:
                    self.recent.append(bool(info.get("success", False)))
            if self.num_timesteps >= self.next_log:
                self.next_log += log_every
                fields = f"step {self.num_timesteps}/{total}"
                if self.recent:
                    fields += f" | success {sum(self.recent) / len(self.recent):.2f}"
                print(fields, flush=True)
            return True

    return _Progress()


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--hidden", type=int, nargs="+", default=[64, 64])
    parser.add_argument("--learning-starts", type=int, default=1000)
    parser.add_argument("--noise-sigma", type=float, default=0.1)
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--learning-rate", type=float, default=1e-3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=None, help="torch.set_num_threads (default: torch's)")
    parser.add_argument("--log-every", type=int, default=1000)
    parser.add_argument("--window", type=int, default=100, help="episodes in the rolling success rate")
    args = parser.parse_args(argv)
    import torch

    if args.threads is not None:
        torch.set_num_threads(args.threads)
    model = build_model(
        args.hidden, args.learning_starts, args.noise_sigma, args.seed, args.batch_size, args.learning_rate
    )
    model.learn(total_timesteps=args.steps, callback=_progress_callback(args.steps, args.log_every, args.window))
    print(f"done: {args.steps} steps", flush=True)


if __name__ == "__main__":
    main()
