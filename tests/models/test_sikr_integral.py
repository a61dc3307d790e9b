"""The symmetric integral: values, the A*sgn(x - J) gradient, plain mode, AMP."""
import pytest
import torch

from lowlight_mm.models.ops import sikr_coords, symmetric_integral


def _sign(x, j):
    # sgn(x - J) with sgn(0) = +1, straight from the formula.
    return torch.where(x - j < 0, -1.0, 1.0)


def test_integral_gradient_is_amplitude_times_sign():
    torch.manual_seed(0)
    p = torch.rand(3, 4, 7, dtype=torch.float64)
    p = (p / p.sum(-1, keepdim=True)).requires_grad_()
    g = torch.randn(3, 4, dtype=torch.float64)
    j = symmetric_integral(p, amplitude=2.0)
    x = torch.arange(7, dtype=torch.float64)
    torch.testing.assert_close(j, (p * x).sum(-1))
    j.backward(g)
    expected = g[..., None] * 2.0 * _sign(x, j.detach()[..., None])
    torch.testing.assert_close(p.grad, expected)


def test_sign_of_zero_is_plus_one():
    # J = 3 exactly: half the mass at 2, half at 4, so x - J = 0 at x = 3.
    p = torch.zeros(1, 1, 6)
    p[0, 0, 2] = p[0, 0, 4] = 0.5
    p.requires_grad_()
    j = symmetric_integral(p, amplitude=3.0)
    assert j.item() == 3.0
    j.sum().backward()
    assert p.grad[0, 0].tolist() == [-3.0, -3.0, -3.0, 3.0, 3.0, 3.0]


def _reference_coords(logits, amplitude):
    """SIKR from the issue's formulas, the gradient swap done by detaching."""
    B, K, H, W = logits.shape
    c = logits.sigmoid().reshape(B, K, -1)
    scores = c.max(-1).values
    p = (c / c.sum(-1, keepdim=True)).reshape(B, K, H, W)
    out = []
    for marg, n in ((p.sum(2), W), (p.sum(3), H)):
        pos = torch.arange(n, dtype=logits.dtype)
        j = (marg * pos).sum(-1)
        if amplitude is not None:
            surrogate = (marg * amplitude *
                         _sign(pos, j.detach()[..., None])).sum(-1)
            j = j.detach() + surrogate - surrogate.detach()
        out.append(j / n)
    return torch.stack(out, -1), scores


@pytest.mark.parametrize('amplitude', [2.0, None])
def test_sikr_coords_match_reference_values_and_grads(amplitude):
    torch.manual_seed(1)
    logits = torch.randn(2, 3, 8, 6, dtype=torch.float64) * 3
    target = torch.rand(2, 3, 2, dtype=torch.float64)
    a = logits.clone().requires_grad_()
    b = logits.clone().requires_grad_()
    coords, scores = sikr_coords(a, amplitude)
    ref_coords, ref_scores = _reference_coords(b, amplitude)
    assert coords.shape == (2, 3, 2) and scores.shape == (2, 3)
    torch.testing.assert_close(coords, ref_coords.float())
    torch.testing.assert_close(scores, ref_scores.float())
    (coords - target.float()).abs().sum().backward()
    (ref_coords - target).abs().sum().backward()
    torch.testing.assert_close(a.grad, b.grad, rtol=1e-4, atol=1e-7)


def test_plain_mode_equals_autograd_of_expectation():
    torch.manual_seed(2)
    logits = torch.randn(1, 2, 5, 4, requires_grad=True)
    coords, _ = sikr_coords(logits, amplitude=None)
    (gx, ) = torch.autograd.grad(coords.sum(), logits)
    l2 = logits.detach().clone().requires_grad_()
    c = l2.sigmoid()
    p = c / c.sum((2, 3), keepdim=True)
    jx = (p.sum(2) * torch.arange(4.)).sum(-1) / 4
    jy = (p.sum(3) * torch.arange(5.)).sum(-1) / 5
    (gref, ) = torch.autograd.grad((jx + jy).sum(), l2)
    torch.testing.assert_close(gx, gref)
    # and it differs from the symmetric one: the swap is real.
    coords_s, _ = sikr_coords(logits, amplitude=2.0)
    (gs, ) = torch.autograd.grad(coords_s.sum(), logits)
    assert not torch.allclose(gs, gx)


def test_runs_under_cpu_autocast_in_fp32():
    torch.manual_seed(3)
    logits = torch.randn(2, 3, 16, 12)
    half = logits.to(torch.bfloat16).requires_grad_()
    with torch.autocast('cpu', dtype=torch.bfloat16):
        coords, scores = sikr_coords(half)
    assert coords.dtype == torch.float32 and scores.dtype == torch.float32
    ref, _ = sikr_coords(half.detach().float())
    torch.testing.assert_close(coords, ref)
    coords.sum().backward()
    assert half.grad.dtype == torch.bfloat16
    assert torch.isfinite(half.grad.float()).all()


def test_rejects_non_4d_logits():
    with pytest.raises(ValueError, match=r'\(B, K, H, W\)'):
        sikr_coords(torch.zeros(2, 3, 4))


@pytest.mark.gpu
def test_cuda_fp16_autocast_matches_cpu_fp32():
    torch.manual_seed(4)
    logits = torch.randn(2, 3, 16, 12)
    cpu = logits.clone().requires_grad_()
    gpu = logits.cuda().half().requires_grad_()
    ref, ref_s = sikr_coords(cpu)
    with torch.autocast('cuda', dtype=torch.float16):
        coords, scores = sikr_coords(gpu)
    assert coords.dtype == torch.float32
    torch.testing.assert_close(coords.cpu(), ref, atol=2e-3, rtol=0)
    torch.testing.assert_close(scores.cpu(), ref_s, atol=2e-3, rtol=0)
    ref.sum().backward()
    coords.sum().backward()
    torch.testing.assert_close(gpu.grad.float().cpu(), cpu.grad, atol=1e-4, rtol=1e-2)
