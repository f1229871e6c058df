"""``ddpg_uav.agent.hyperparams``: AgentConfig's defaults, its validation messages, its use as the Hydra schema of
the ``agent`` group, and the device spec."""

from __future__ import annotations

import pytest
import torch

from ddpg_uav.agent.hyperparams import AgentConfig, NoiseKind, resolve_device
from ddpg_uav.agent.networks import ActionInput, Activation

CPU = torch.device("cpu")


def test_agent_config_defaults_and_validation_messages() -> None:
    cfg = AgentConfig()
    assert cfg.hidden_sizes == [256, 256] and cfg.batch_size == 256 and cfg.buffer_size == 1_000_000
    assert (cfg.gamma, cfg.tau, cfg.actor_lr, cfg.critic_lr) == (0.99, 0.005, 1e-4, 1e-3)
    assert cfg.noise is NoiseKind.OU and cfg.noise_dt is None
    assert AgentConfig().hidden_sizes is not AgentConfig().hidden_sizes  # no shared mutable default
    cases = {
        "gamma": ({"gamma": 1.5}, "agent.gamma must be in [0, 1], got 1.5"),
        "tau": ({"tau": 0.0}, "agent.tau must be in (0, 1], got 0.0"),
        "hidden_sizes": ({"hidden_sizes": []}, "agent.hidden_sizes must be"),
        "batch_size": ({"batch_size": 0}, "agent.batch_size must be an int >= 1, got 0"),
        "batch>buffer": ({"batch_size": 64, "buffer_size": 10}, "agent.batch_size must be <="),
        "actor_lr": ({"actor_lr": -1.0}, "agent.actor_lr must be > 0, got -1.0"),
        "max_grad_norm": ({"max_grad_norm": 0.0}, "agent.max_grad_norm must be > 0 or null"),
        "activation": ({"activation": "swish"}, "agent.activation must be one of"),
        "noise_theta": ({"noise_theta": 30.0, "noise_dt": 0.1}, "agent.noise_theta must be < 2 / agent.noise_dt"),
    }
    for kwargs, msg in cases.values():
        with pytest.raises(ValueError, match=msg.replace("(", r"\(").replace(")", r"\)").replace("[", r"\[")):
            AgentConfig(**kwargs)


def test_agent_config_is_an_omegaconf_structured_schema() -> None:
    omegaconf = pytest.importorskip("omegaconf")
    OmegaConf = omegaconf.OmegaConf
    schema = OmegaConf.structured(AgentConfig)
    merged = OmegaConf.merge(
        schema,
        OmegaConf.from_dotlist(
            ["hidden_sizes=[64,64]", "activation=tanh", "action_input=SECOND", "noise=gaussian", "max_grad_norm=1.0"]
        ),
    )
    merged_obj = OmegaConf.to_object(merged)
    assert isinstance(merged_obj, AgentConfig)
    assert merged_obj.hidden_sizes == [64, 64] and merged_obj.activation is Activation.TANH
    assert merged_obj.action_input is ActionInput.SECOND and merged_obj.noise is NoiseKind.GAUSSIAN
    bad = OmegaConf.merge(schema, OmegaConf.from_dotlist(["gamma=2.0"]))
    with pytest.raises(ValueError, match="agent.gamma"):
        AgentConfig.validate(bad)  # validate() also works on the DictConfig itself


def test_resolve_device() -> None:
    assert resolve_device("cpu") == CPU
    assert resolve_device(CPU) == CPU
    assert resolve_device("auto") == (torch.device("cuda") if torch.cuda.is_available() else CPU)
    with pytest.raises(ValueError, match="device must be"):
        resolve_device("tpu-please")
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="CUDA is not available"):
            resolve_device("cuda")
