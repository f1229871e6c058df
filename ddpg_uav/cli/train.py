"""Train DDPG: ``python -m ddpg_uav.cli.train task=position [agent.*=...] [train.*=...] [seed=N]``.

The command line around :class:`ddpg_uav.training.loop.Trainer`: :func:`main` composes ``conf/`` with Hydra,
checks every value, and :func:`~ddpg_uav.cli.common.run_training` trains into the run directory
``outputs/<task>/<time>/`` (config in ``.hydra/``, TensorBoard events, ``checkpoints/``, ``eval/``), turning each
known failure into one line on stderr and an exit status: config 2, numerical fault 3, I/O 4, SIGINT / SIGTERM
128 + the signal (130 / 143, after saving latest.pt; the line names the command that resumes the run).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from ddpg_uav.cli.common import EXIT_CONFIG, EXIT_IO, run_training
from ddpg_uav.config import register_configs
from ddpg_uav.errors import ConfigError, RunDirError
from ddpg_uav.training.resume import prepare_argv


@hydra.main(config_path="../../conf", config_name="config", version_base="1.3")
def _hydra_main(cfg: DictConfig) -> Optional[float]:
    hydra_cfg = HydraConfig.get()
    return run_training(cfg, Path(hydra_cfg.runtime.output_dir), list(hydra_cfg.overrides.task))


def main() -> None:
    register_configs()
    try:
        sys.argv = prepare_argv(sys.argv)
    except ConfigError as err:
        print(f"ddpg-uav-train: config error: {err}", file=sys.stderr)
        sys.exit(EXIT_CONFIG)
    except RunDirError as err:
        print(f"ddpg-uav-train: cannot write: {err}", file=sys.stderr)
        sys.exit(EXIT_IO)
    _hydra_main()


if __name__ == "__main__":
    main()
