"""Actor mu(s) and critic Q(s, a) (paper section 3.2): layout options, initialisation, batch norm."""

from __future__ import annotations

import math

import pytest
import torch
from torch import nn

from ddpg_uav.agent.networks import ActionInput, Activation, Actor, Critic, init_generator


def _gen(seed: int = 0) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def test_actor_output_is_tanh_bounded_with_right_shape() -> None:
    actor = Actor(3, 2, [16, 16], generator=_gen())
    a = actor(torch.randn(5, 3) * 1e4)
    assert a.shape == (5, 2) and torch.all(a.abs() <= 1)


def test_final_layers_small_uniform_and_hidden_fan_in_uniform() -> None:
    f = 3e-3
    actor = Actor(3, 1, [64, 32], final_layer_init=f, generator=_gen())
    critic = Critic(3, 1, [64, 32], final_layer_init=f, generator=_gen(1))
    for out in (actor.out, critic.out):
        assert out.weight.abs().max() <= f and out.bias.abs().max() <= f
    for layer in [*actor.hidden, *critic.hidden]:
        bound = 1 / math.sqrt(layer.in_features)
        assert layer.weight.abs().max() <= bound and layer.weight.abs().max() > 0.8 * bound


def test_init_is_seeded_and_leaves_global_rng_alone() -> None:
    state = torch.random.get_rng_state()
    a, b, c = (Actor(3, 1, [8, 8], generator=_gen(s)) for s in (0, 0, 1))
    assert torch.equal(torch.random.get_rng_state(), state)
    assert all(torch.equal(p, q) for p, q in zip(a.parameters(), b.parameters()))
    assert not torch.equal(a.hidden[0].weight, c.hidden[0].weight)


def test_critic_action_at_first_layer_hand_value() -> None:
    critic = Critic(1, 1, [1, 1], action_input=ActionInput.FIRST)
    assert critic.hidden[0].in_features == 2 and critic.hidden[1].in_features == 1
    with torch.no_grad():
        critic.hidden[0].weight.copy_(torch.tensor([[2.0, -1.0]]))
        critic.hidden[0].bias.zero_()
        critic.hidden[1].weight.fill_(1.0)
        critic.hidden[1].bias.fill_(0.25)
        critic.out.weight.fill_(3.0)
        critic.out.bias.fill_(0.5)
    # relu(2*1 - 0.5) = 1.5 -> relu(1.5 + .25) = 1.75 -> 3 * 1.75 + .5 = 5.75
    q = critic(torch.tensor([[1.0]]), torch.tensor([[0.5]]))
    assert q.shape == (1,)
    torch.testing.assert_close(q, torch.tensor([5.75]))


def test_critic_action_at_second_layer_hand_value() -> None:
    critic = Critic(1, 1, [1, 1], action_input=ActionInput.SECOND)
    assert critic.hidden[0].in_features == 1 and critic.hidden[1].in_features == 2
    with torch.no_grad():
        critic.hidden[0].weight.fill_(2.0)
        critic.hidden[0].bias.zero_()
        critic.hidden[1].weight.copy_(torch.tensor([[1.0, -1.0]]))  # input [h, a]
        critic.hidden[1].bias.zero_()
        critic.out.weight.fill_(3.0)
        critic.out.bias.fill_(0.5)
    # h0 = relu(2 * 1) = 2 -> h1 = relu(2 - 0.5) = 1.5 -> 3 * 1.5 + .5 = 5
    torch.testing.assert_close(critic(torch.tensor([[1.0]]), torch.tensor([[0.5]])), torch.tensor([5.0]))


def test_critic_second_with_one_hidden_layer_feeds_action_to_output() -> None:
    critic = Critic(3, 2, [8], action_input="second", generator=_gen())
    assert critic.out.in_features == 8 + 2
    a = torch.zeros(4, 2, requires_grad=True)
    critic(torch.randn(4, 3), a).sum().backward()
    assert a.grad is not None and a.grad.abs().sum() > 0


@pytest.mark.parametrize("activation", list(Activation))
def test_every_activation_runs_forward_and_backward(activation: Activation) -> None:
    actor = Actor(3, 1, [8], activation=activation, generator=_gen())
    critic = Critic(3, 1, [8, 8], activation=activation.value, generator=_gen())
    s = torch.randn(6, 3)
    loss = critic(s, actor(s)).mean()
    loss.backward()
    assert all(p.grad is not None for p in actor.parameters())


def test_batch_norm_layout_and_eval_mode_uses_running_statistics() -> None:
    actor = Actor(3, 1, [8, 8], batch_norm=True, generator=_gen())
    critic = Critic(3, 1, [8, 8], batch_norm=True, action_input=ActionInput.SECOND, generator=_gen())
    n_bn = lambda m: sum(isinstance(x, nn.BatchNorm1d) for x in m.modules())  # noqa: E731
    assert n_bn(actor) == 3  # state input + both hidden layers
    assert n_bn(critic) == 2  # state input + the layer before the action enters
    assert n_bn(Critic(3, 1, [8, 8], batch_norm=True)) == 1  # action at the first layer: state input only
    s = torch.randn(32, 3) * 3 + 1
    actor.train()
    actor(s)
    actor.eval()
    with torch.no_grad():
        single = actor(s[:1])
        batch = actor(s)[:1]
    torch.testing.assert_close(single, batch)  # eval: per-sample, no batch coupling


def test_bad_arguments_raise() -> None:
    with pytest.raises(ValueError, match="hidden_sizes must be"):
        Actor(3, 1, [])
    with pytest.raises(ValueError, match="activation must be one of"):
        Actor(3, 1, [4], activation="swish")
    with pytest.raises(ValueError, match="action_input must be one of"):
        Critic(3, 1, [4], action_input="third")
    with pytest.raises(ValueError, match="obs_dim must be"):
        Critic(0, 1, [4])


POSITION_MIRROR = ([1.0, -1.0, 1.0, -1.0], [-1.0])  # distance, bearing, |N_a|, turn steps; N_a


def test_a_symmetric_actor_is_the_formula_and_mirrors_its_command() -> None:
    actor = Actor(4, 1, [32, 32], generator=_gen(), mirror=POSITION_MIRROR)
    plain = Actor(4, 1, [32, 32], generator=_gen())  # the same weights, no mirror
    signs = torch.tensor(POSITION_MIRROR[0])
    s = torch.randn(300, 4, generator=_gen(1))
    with torch.no_grad():
        z, z_mirrored = (torch.atanh(plain(x).double().clamp(-1 + 1e-15, 1 - 1e-15)) for x in (s, s * signs))
    expected = torch.tanh(0.5 * (z - z_mirrored))  # tanh((z(s) + A z(S s)) / 2) with A = -1
    torch.testing.assert_close(actor(s).double(), expected, atol=1e-5, rtol=0)
    torch.testing.assert_close(actor(s * signs), -actor(s), atol=1e-7, rtol=0)
    on_the_line_of_sight = torch.tensor([[0.7, 0.0, 0.3, 0.0], [2.0, 0.0, 0.0, 0.0]])
    assert torch.equal(actor(on_the_line_of_sight), torch.zeros(2, 1))
    assert actor.mirror() == POSITION_MIRROR and plain.mirror() is None
    assert actor.state_dict().keys() == plain.state_dict().keys()  # the signs are not saved: they come from the task


def test_a_symmetric_actor_refuses_signs_that_do_not_fit() -> None:
    with pytest.raises(ValueError, match=r"needs 4 observation signs of \+1 or -1, got \[1.0, -1.0\]"):
        Actor(4, 1, [8], mirror=([1.0, -1.0], [-1.0]))
    with pytest.raises(ValueError, match=r"needs 1 action signs of \+1 or -1, got \[0.5\]"):
        Actor(4, 1, [8], mirror=(POSITION_MIRROR[0], [0.5]))


@pytest.mark.parametrize("mirror", [None, POSITION_MIRROR])
def test_the_actor_is_the_tanh_of_its_preactivation(mirror) -> None:
    actor = Actor(4, 1, [16, 16], generator=_gen(), mirror=mirror)
    obs = torch.randn(64, 4, generator=_gen(1))
    z = actor.preactivation(obs)
    assert z.shape == (64, 1)
    assert torch.equal(actor(obs), torch.tanh(z))  # the same kernels, bit for bit
    with torch.no_grad():
        actor.out.weight.mul_(1e4)  # saturated: the action says 1.0, the preactivation still tells them apart
    z = actor.preactivation(obs)
    assert bool((actor(obs).abs() == 1.0).any()) and z.abs().max() > 10


def test_init_generator_takes_a_generator_or_an_int_seed() -> None:
    gen = torch.Generator().manual_seed(3)
    assert init_generator(gen) is gen
    assert torch.equal(init_generator(3).get_state(), torch.Generator().manual_seed(3).get_state())
    for bad in (True, 1.5, "3"):
        with pytest.raises(ValueError, match="seed must be an int or a torch.Generator"):
            init_generator(bad)  # type: ignore[arg-type]
