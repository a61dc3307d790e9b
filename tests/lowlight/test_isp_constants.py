"""The per-sample constants of the fast path, against numpy's own formulas
(the fast path computes them in plain floats and numpy's gufuncs directly;
the output bytes depend on every bit of them)."""
import numpy as np
import pytest

from lowlight_mm.lowlight import isp


def _weights(rng, i):
    # the draws of sample_params, and weights spread over 16 decades
    if i % 2:
        return 1e-8 + (1e8 - 1e-8) * rng.random(4)
    return rng.random(4) * 10.0 ** rng.integers(-8, 9, 4)


def test_rgb2cam_matrix_equals_numpys_formula_bit_for_bit():
    def numpy_formula(w):  # the formula as it was written in numpy
        xyz2cam = np.dot((w / w.sum()).reshape(1, 4), isp.XYZ2CAMS.reshape(4, 9)).reshape(3, 3)
        rgb2cam = xyz2cam @ isp.RGB2XYZ
        return rgb2cam / rgb2cam.sum(axis=-1, keepdims=True)

    rng = np.random.default_rng(5)
    cases = [_weights(rng, i) for i in range(20000)] + list(np.eye(4))
    for w in cases:
        got = isp.rgb2cam_matrix(w)
        assert got.dtype == np.float64 and got.shape == (3, 3)
        assert np.array_equal(got, numpy_formula(w)), w


def test_sample_params_rgb2cam_is_rgb2cam_matrix_of_its_draws():
    for i in range(300):
        rng, again = isp.derive_rng(0, i), isp.derive_rng(0, i)
        p = isp.sample_params(rng)
        again.random()  # gamma, drawn first
        w = np.random.Generator(again.bit_generator).uniform(1e-8, 1e8, size=4)
        assert p['rgb2cam'] == isp.rgb2cam_matrix(w).tolist()


def test_inverse_is_np_linalg_inv_bit_for_bit():
    rng = np.random.default_rng(6)
    for i in range(20000):
        m = isp.rgb2cam_matrix(_weights(rng, i)) if i % 2 else rng.normal(size=(3, 3))
        assert np.array_equal(isp._inv(m), np.linalg.inv(m))
        assert np.array_equal(isp._inv(m, m.tolist()), np.linalg.inv(m))


@pytest.mark.parametrize('m', [np.zeros((3, 3)), np.ones((3, 3)),
                               np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]])])
def test_inverse_of_a_singular_matrix_raises_as_numpy(m):
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.inv(m)
    with pytest.raises(np.linalg.LinAlgError):
        isp._inv(m)


def test_inverse_of_overflowing_determinant_is_numpys():
    m = np.diag([1e300, 1e300, 1e300])  # det overflows: numpy's path
    assert np.array_equal(isp._inv(m), np.linalg.inv(m))
