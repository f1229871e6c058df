"""``ddpg_uav.agent.fast.products``: which kernels take the hand-derived update's matrix products, and what that
changes."""

from __future__ import annotations

import pytest
import torch

from ddpg_uav.agent.buffer import ReplayBatch
from ddpg_uav.agent.ddpg import DDPG, AgentConfig, AutogradUpdate
from ddpg_uav.agent.fast.manual_update import ManualUpdate
from ddpg_uav.agent.fast.products import (
    TORCH_PRODUCTS,
    MatrixProducts,
    describe,
    onednn_unavailable_reason,
    update_products,
)

needs_onednn = pytest.mark.skipif(
    onednn_unavailable_reason(torch.device("cpu")) is not None, reason="no oneDNN in this torch build"
)


def _operands(batch: int, out_features: int, in_features: int) -> tuple[torch.Tensor, ...]:
    g = torch.Generator().manual_seed(0)
    x = torch.randn(batch, in_features, generator=g)
    weight = torch.randn(out_features, in_features, generator=g) / in_features**0.5
    bias = torch.randn(out_features, generator=g)
    dz = torch.randn(batch, out_features, generator=g)
    return x, weight, bias, dz


def _all_three(products: MatrixProducts, x, weight, bias, dz) -> list[torch.Tensor]:
    return [products.linear(x, weight, bias), products.weight_grad(dz, x), products.input_grad(dz, weight)]


def _textbook(x, weight, bias, dz) -> list[torch.Tensor]:
    return [torch.addmm(bias, x, weight.t()), dz.t().mm(x), dz.mm(weight)]


@pytest.mark.parametrize("shape", [(256, 256, 256), (256, 64, 3), (7, 1, 64)])
def test_torch_products_are_torch_own_kernels_bit_for_bit(shape) -> None:
    operands = _operands(*shape)
    for got, want in zip(_all_three(TORCH_PRODUCTS, *operands), _textbook(*operands)):
        assert torch.equal(got, want)


@needs_onednn
def test_wide_layers_go_through_onednn_and_agree_with_torch_to_rounding() -> None:
    x, weight, bias, dz = _operands(256, 256, 256)
    wide = _all_three(MatrixProducts(256), x, weight, bias, dz)
    lp = torch.ops.mkldnn._linear_pointwise
    onednn = [
        lp(x, weight, bias, "none", [], ""),
        lp(dz.t(), x.t(), None, "none", [], ""),
        lp(dz, weight.t(), None, "none", [], ""),
    ]
    for got, want, textbook in zip(wide, onednn, _textbook(x, weight, bias, dz)):
        assert torch.equal(got, want)
        torch.testing.assert_close(got, textbook, rtol=1e-5, atol=1e-4)


@pytest.mark.parametrize("shape", [(256, 255, 256), (256, 256, 255), (256, 64, 3)])
def test_a_layer_narrower_than_the_width_in_either_dimension_stays_on_torch(shape) -> None:
    operands = _operands(*shape)
    for got, want in zip(_all_three(MatrixProducts(256), *operands), _textbook(*operands)):
        assert torch.equal(got, want)


@needs_onednn
def test_onednn_products_give_the_same_bits_on_one_and_two_threads() -> None:
    operands = _operands(256, 256, 256)
    previous = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        one = _all_three(MatrixProducts(256), *operands)
        torch.set_num_threads(2)
        two = _all_three(MatrixProducts(256), *operands)
    finally:
        torch.set_num_threads(previous)
    assert all(torch.equal(a, b) for a, b in zip(one, two))


def test_update_products_keeps_torch_kernels_where_onednn_does_not_apply() -> None:
    cpu = torch.device("cpu")
    assert update_products(None, cpu, autocast=False) is TORCH_PRODUCTS
    assert update_products(256, cpu, autocast=True) is TORCH_PRODUCTS  # bfloat16: autocast picks the kernels
    assert update_products(256, torch.device("cuda"), autocast=False) is TORCH_PRODUCTS
    assert "cuda" in str(onednn_unavailable_reason(torch.device("cuda")))


def test_a_build_whose_onednn_refuses_the_product_keeps_torch_kernels(monkeypatch: pytest.MonkeyPatch) -> None:
    class Refusing:
        def _linear_pointwise(self, *args: object) -> None:
            raise RuntimeError("mkldnn_linear_pointwise: not supported on this platform")

    monkeypatch.setattr(torch.ops, "mkldnn", Refusing())
    cpu = torch.device("cpu")
    assert onednn_unavailable_reason(cpu) == (
        "oneDNN refused a float32 product here (mkldnn_linear_pointwise: not supported on this platform)"
    )
    assert update_products(256, cpu, autocast=False) is TORCH_PRODUCTS


@needs_onednn
def test_update_products_takes_onednn_for_float32_on_the_cpu() -> None:
    products = update_products(128, torch.device("cpu"), autocast=False)
    assert products is not TORCH_PRODUCTS and products.min_width == 128


def _batch(obs_dim: int) -> ReplayBatch:
    g = torch.Generator().manual_seed(3)
    return ReplayBatch(
        torch.randn(256, obs_dim, generator=g),
        torch.rand(256, 1, generator=g) * 2 - 1,
        torch.randn(256, generator=g),
        torch.randn(256, obs_dim, generator=g),
        (torch.rand(256, generator=g) < 0.05).float(),
    )


def _after_updates(n: int, **kw) -> DDPG:
    agent = DDPG(4, 1, AgentConfig(hidden_sizes=[256, 256], **kw), "cpu", seed=0)
    batch = _batch(4)
    for _ in range(n):
        agent.update(batch)
    return agent


@needs_onednn
def test_a_wide_update_through_onednn_follows_the_autograd_update_to_rounding() -> None:
    """The same maths: one full update (eqs. 18, 21, 23) of [256, 256] networks, oneDNN's products against
    autograd's (torch's kernels), every parameter within float32 rounding; and not the same bits, so the option
    is what decides them."""
    onednn, autograd = _after_updates(1), _after_updates(1, gradients="autograd")
    assert isinstance(onednn.strategy, ManualUpdate) and onednn.strategy.products.min_width == 256
    assert isinstance(autograd.strategy, AutogradUpdate)
    differs = False
    for name in ("actor", "critic", "actor_target", "critic_target"):
        for p, q in zip(getattr(onednn, name).parameters(), getattr(autograd, name).parameters()):
            torch.testing.assert_close(p, q, rtol=1e-5, atol=1e-6)
            differs |= not torch.equal(p, q)
    assert differs


def test_onednn_min_width_null_gives_the_torch_kernels_update_bit_for_bit() -> None:
    torch_kernels, autograd = _after_updates(3, onednn_min_width=None), _after_updates(3, gradients="autograd")
    for name in ("actor", "critic"):
        for p, q in zip(getattr(torch_kernels, name).parameters(), getattr(autograd, name).parameters()):
            assert torch.equal(p, q)


def test_acting_keeps_torch_kernels_whatever_the_width() -> None:
    """Evaluation numbers of a checkpoint do not depend on agent.onednn_min_width."""
    a, b = _after_updates(0), _after_updates(0, onednn_min_width=None)
    obs = torch.randn(100, 4, generator=torch.Generator().manual_seed(4)).numpy()
    assert (a.act(obs) == b.act(obs)).all()


@pytest.mark.parametrize("bad", [0, -1, 2.5, True])
def test_onednn_min_width_refuses_what_is_not_a_width(bad) -> None:
    with pytest.raises(ValueError, match=r"agent.onednn_min_width must be an int >= 1 or null"):
        AgentConfig(onednn_min_width=bad)


def test_the_start_line_says_which_layers_take_onednn_and_why_none_do() -> None:
    weights = [(256, 4), (256, 256), (1, 256), (256, 5), (256, 256), (1, 256)]
    line = describe(256, MatrixProducts(256), weights, "")
    assert line is not None and "oneDNN for 2 of the update's 6 layers" in line
    refused = describe(256, TORCH_PRODUCTS, weights, "agent.precision=bfloat16 leaves the kernels to autocast")
    assert refused == (
        "matrix products: torch's own kernels (agent.onednn_min_width=256: agent.precision=bfloat16 leaves the "
        "kernels to autocast)"
    )
    assert describe(256, MatrixProducts(256), [(64, 4), (64, 64), (1, 64)], "") is None  # nothing wide: no line
    assert describe(None, TORCH_PRODUCTS, weights, "") is None


def test_the_start_line_names_the_strategys_kernels() -> None:
    """DDPG.products_summary asks its update strategy: autograd keeps torch's kernels and says so; the hand-derived
    strategy names the layers oneDNN takes (where this build has it), or says why none; narrow nets say nothing."""
    autograd = DDPG(4, 1, AgentConfig(hidden_sizes=[256, 256], gradients="autograd"), "cpu", seed=0)
    assert autograd.products_summary() == (
        "matrix products: torch's own kernels (agent.onednn_min_width=256: the update takes autograd's path, which "
        "keeps torch's kernels)"
    )
    manual = DDPG(4, 1, AgentConfig(hidden_sizes=[256, 256]), "cpu", seed=0).products_summary()
    if onednn_unavailable_reason(torch.device("cpu")) is None:
        assert manual is not None and manual.startswith("matrix products: oneDNN for 2 of the update's 6 layers")
    else:
        assert manual is not None and manual.startswith("matrix products: torch's own kernels")
    assert DDPG(4, 1, AgentConfig(hidden_sizes=[64, 64]), "cpu", seed=0).products_summary() is None
