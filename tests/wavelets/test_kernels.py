"""Spectral kernels (Table 1): formulas, shapes, composition, sup."""

import numpy as np
import pytest

import mhw

LAM = np.array([0.0, 0.1, 0.5, 1.0, 3.0, 10.0])


def test_formulas_and_shapes():
    assert np.allclose(mhw.heat(2.0)(LAM), np.exp(-2 * LAM))
    assert np.allclose(mhw.mexican_hat(2.0)(LAM), LAM * np.exp(-2 * LAM))
    assert np.allclose(mhw.mexican_hat(2.0, order=3)(LAM), LAM**3 * np.exp(-2 * LAM))
    assert np.allclose(mhw.biharmonic(2.0)(LAM), LAM**2 * np.exp(-2 * LAM))
    assert np.allclose(mhw.wavelets.laplace_beltrami_kernel()(LAM), LAM)
    t = np.array([1.0, 2.0, 4.0])
    multi = mhw.mexican_hat(t)(LAM)
    assert multi.shape == (3, LAM.size)
    assert np.allclose(multi, LAM[None] * np.exp(-np.outer(t, LAM)))
    assert mhw.heat([3.0])(LAM).shape == (1, LAM.size)  # a sequence keeps its scale axis


def test_composition_follows_the_paper():
    t = [1.0, 5.0]
    # Eq. 11: the MHW is the product of the Laplace–Beltrami kernel and the heat kernel
    assert np.allclose((mhw.wavelets.laplace_beltrami_kernel() * mhw.heat(t))(LAM), mhw.mexican_hat(t)(LAM))
    # Eq. 22: discrete MHW as a difference of heat kernels
    band = mhw.heat([0.0, 1.0]) - mhw.heat([1.0, 5.0])
    assert np.allclose(band(LAM), mhw.wavelets.dwt_band([0.0, 1.0], [1.0, 5.0])(LAM))
    assert np.allclose((2 * mhw.heat(1.0) + 1)(LAM), 2 * np.exp(-LAM) + 1)
    assert np.allclose((-mhw.heat(1.0))(LAM), -np.exp(-LAM))
    assert np.allclose((1 - mhw.heat(1.0))(LAM), 1 - np.exp(-LAM))
    with pytest.raises(ValueError, match="scales"):
        mhw.heat([1.0, 2.0]) * mhw.heat([1.0, 2.0, 3.0])
    assert np.allclose(mhw.heat(t)[1](LAM), np.exp(-5 * LAM))


def test_user_kernel():
    g = mhw.wavelets.spectral_kernel(lambda lam, t: 1 / (1 + t * lam), scales=[1.0, 2.0])
    assert np.allclose(g(LAM)[1], 1 / (1 + 2 * LAM))
    h = mhw.wavelets.spectral_kernel(np.sqrt)
    assert np.allclose(h(LAM), np.sqrt(LAM))


@pytest.mark.parametrize("t, p", [(0.5, 1), (3.0, 1), (2.0, 2), (10.0, 3)])
def test_sup_of_the_mexican_hat_is_analytic(t, p):
    k = mhw.mexican_hat(t, p)
    # max of λᵖ e^{−λt} is at λ = p/t: (p/t)ᵖ e^{−p}
    assert float(k.sup(0.0)) == pytest.approx((p / t) ** p * np.exp(-p), rel=1e-12)
    lam_k = 3 * p / t  # beyond the peak the sup is the value at the start
    assert float(k.sup(lam_k)) == pytest.approx(lam_k**p * np.exp(-lam_k * t), rel=1e-12)
    assert float(mhw.heat(t).sup(2.0)) == pytest.approx(np.exp(-2 * t))


@pytest.mark.parametrize("bad", [-1.0, np.nan, [[1.0]], []])
def test_bad_scales(bad):
    with pytest.raises(ValueError, match="scale"):  # each message names the scales and what is wrong
        mhw.heat(bad)
