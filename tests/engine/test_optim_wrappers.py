"""BF16OptimWrapper: bf16 autocast training without a GPU or a loss scaler."""
import pytest
import torch
import torch.nn as nn
from mmengine.registry import DefaultScope

import lowlight_mm  # noqa: F401
from lowlight_mm.engine import BF16OptimWrapper


class _Net(nn.Module):
    def __init__(self):
        super().__init__()
        self.body = nn.Sequential(nn.Conv2d(3, 8, 3, padding=1), nn.ReLU())
        self.final = nn.Conv2d(8, 1, 1)

    def forward(self, x):
        return self.final(self.body(x))


def _wrapper(model, **kw):
    # 'emulate': these tests are about bf16 semantics, which hold on any CPU;
    # the policy for CPUs without native bf16 has its own tests below.
    kw.setdefault('unsupported', 'emulate')
    return BF16OptimWrapper(optimizer=torch.optim.Adam(model.parameters(), 1e-2), **kw)


def test_registered_for_pose_and_action_scopes():
    from mmaction.registry import OPTIM_WRAPPERS as A
    from mmpose.registry import OPTIM_WRAPPERS as P
    assert P.get('BF16OptimWrapper') is BF16OptimWrapper
    assert A.get('BF16OptimWrapper') is BF16OptimWrapper


def test_builds_from_a_config_through_mmengine():
    from mmengine.optim import build_optim_wrapper
    model = _Net()
    with DefaultScope.overwrite_default_scope('mmpose'):
        ow = build_optim_wrapper(model, dict(type='BF16OptimWrapper', fp32_modules=['final'],
                                             optimizer=dict(type='Adam', lr=1e-3)))
    assert isinstance(ow, BF16OptimWrapper) and ow.fp32_modules == ('final',)


def test_forward_runs_in_bf16_and_parameters_stay_fp32():
    torch.manual_seed(0)
    model = _Net()
    ow = _wrapper(model)
    x = torch.randn(4, 3, 8, 8)
    with ow.optim_context(model):
        assert model.body(x).dtype == torch.bfloat16
        loss = model(x).float().square().mean()
    ow.update_params(loss)
    assert all(p.dtype == torch.float32 for p in model.parameters())
    assert all(p.grad is None or p.grad.dtype == torch.float32 for p in model.parameters())
    assert model(x).dtype == torch.float32  # autocast ends with the context


def test_fp32_modules_outputs_are_float32_and_numpy_ready():
    model = _Net()
    ow = _wrapper(model, fp32_modules=['final'])
    x = torch.randn(2, 3, 8, 8)
    with ow.optim_context(model):
        out = model(x)
        assert model.body(x).dtype == torch.bfloat16
    assert out.dtype == torch.float32
    out.detach().numpy()  # what mmpose's HeatmapHead.loss does for its accuracy
    with ow.optim_context(model):  # the hook is installed once, not per step
        model(x)
    assert len(model.final._forward_hooks) == 1


def test_unknown_fp32_module_is_a_clear_error():
    model = _Net()
    ow = _wrapper(model, fp32_modules=['head.final_layer'])
    with pytest.raises(KeyError, match="no submodule 'head.final_layer'"):
        with ow.optim_context(model):
            pass


def test_training_under_bf16_converges():
    torch.manual_seed(0)
    model = _Net()
    ow = _wrapper(model, fp32_modules=['final'])
    x = torch.randn(16, 3, 8, 8)
    target = x.mean(1, keepdim=True)
    losses = []
    for _ in range(150):
        with ow.optim_context(model):
            loss = (model(x) - target).abs().mean()
        ow.update_params(loss)
        losses.append(loss.item())
    assert losses[-1] < 0.3 * losses[0], (losses[0], losses[-1])


def test_fp32_module_patterns_may_match_several_or_none():
    model = _Net()
    ow = _wrapper(model, fp32_modules=['*final', '*no_such_layer*'])
    x = torch.randn(2, 3, 8, 8)
    with ow.optim_context(model):
        assert model(x).dtype == torch.float32
        assert model.body(x).dtype == torch.bfloat16


@pytest.mark.parametrize('native', [True, False])
def test_default_policy_autocasts_only_where_the_cpu_has_native_bf16(monkeypatch, native):
    from lowlight_mm.engine import optim_wrappers
    monkeypatch.setattr(optim_wrappers, 'cpu_has_bf16', lambda: native)
    model = _Net()
    ow = BF16OptimWrapper(optimizer=torch.optim.Adam(model.parameters(), 1e-2))
    x = torch.randn(2, 3, 8, 8)
    for _ in range(2):
        with ow.optim_context(model):
            dtype = model.body(x).dtype
        assert dtype == (torch.bfloat16 if native else torch.float32)
    assert ow._warned is (not native)  # warned once, on the fallback only


def test_fp32_fallback_still_steps_the_optimizer(monkeypatch):
    from lowlight_mm.engine import optim_wrappers
    monkeypatch.setattr(optim_wrappers, 'cpu_has_bf16', lambda: False)
    torch.manual_seed(0)
    model = _Net()
    before = [p.detach().clone() for p in model.parameters()]
    ow = BF16OptimWrapper(optimizer=torch.optim.SGD(model.parameters(), 0.1))
    x = torch.randn(4, 3, 8, 8)
    with ow.optim_context(model):
        loss = model(x).square().mean()
    ow.update_params(loss)
    # One SGD step in fp32: p - lr * grad, the gradient taken by hand again.
    model2 = _Net()
    for p2, p0 in zip(model2.parameters(), before):
        p2.data.copy_(p0)
    model2(x).square().mean().backward()
    for p, p2 in zip(model.parameters(), model2.parameters()):
        torch.testing.assert_close(p, p2.detach() - 0.1 * p2.grad)


def test_error_policy_refuses_a_cpu_without_bf16(monkeypatch):
    from lowlight_mm.engine import optim_wrappers
    monkeypatch.setattr(optim_wrappers, 'cpu_has_bf16', lambda: False)
    model = _Net()
    ow = _wrapper(model, unsupported='error')
    with pytest.raises(RuntimeError, match='no native bfloat16'):
        with ow.optim_context(model):
            pass


def test_unknown_policy_is_a_clear_error():
    model = _Net()
    with pytest.raises(ValueError, match="unsupported must be one of"):
        _wrapper(model, unsupported='fp16')
