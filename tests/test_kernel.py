"""M4 kernel: normalisation, gradient, h-derivative; drag kernels' normalisation (PHYSICS.md section 3)."""

import numpy as np
import pytest
from scipy.integrate import quad

from dustsph.kernel import drag_kernel, kernel_dwdh, kernel_f, kernel_w


@pytest.mark.parametrize("h", [0.3, 1.0, 2.5])
def test_kernel_integrates_to_one(h):
    val, _ = quad(
        lambda r: 4 * np.pi * r * r * kernel_w(r, h), 0, 2 * h, points=[h], epsabs=1e-13, epsrel=1e-13
    )
    assert abs(val - 1) < 1e-6


def test_gradient_matches_finite_difference():
    h = 0.7
    for r in np.linspace(0.01, 1.99 * h, 57):
        eps = 1e-6
        fd = (kernel_w(r + eps, h) - kernel_w(r - eps, h)) / (2 * eps)
        assert kernel_f(r, h) * r == pytest.approx(fd, rel=1e-6, abs=1e-9)
        fdh = (kernel_w(r, h + eps) - kernel_w(r, h - eps)) / (2 * eps)
        assert kernel_dwdh(r, h) == pytest.approx(fdh, rel=1e-6, abs=1e-9)
    assert kernel_w(2 * h, h) == 0.0 and kernel_f(2.01 * h, h) == 0.0


@pytest.mark.parametrize("kind", [0, 1])
def test_drag_kernels_isotropic_weight(kind):
    """3 * int D (x_hat)^2 d^3r = int D d^3 r must be 1 for the drag rate to be 1/t_s."""
    h = 1.0
    val, _ = quad(lambda r: 4 * np.pi * r * r * drag_kernel(r, h, kind), 0, 2, points=[1.0], epsabs=1e-13)
    assert abs(val - 1) < 1e-6
    assert drag_kernel(0.0, h, 0) == 0.0  # the double hump vanishes at r = 0
