"""The wave-reflection tract against analytic tube acoustics and a plain-Python twin."""

from __future__ import annotations

import numpy as np
import pytest

import tract
import tract.kernels as TK

from naive import flow_naive, kl_junction

SR = 44100.0
C = 350.0
DZ = C / (2 * SR)


def test_uniform_tube_resonances_are_odd_quarter_waves():
    """Closed at the glottis, ideally open at the lips: f_k = (2k - 1) c / 4L exactly."""
    af = tract.uniform(0.17, 3e-4, DZ)
    f = tract.resonances(af, SR, lips="open", lossless=True)[:5]
    ref = np.array([(2 * k - 1) * C / (4 * af.length_m) for k in range(1, 6)])
    np.testing.assert_allclose(f, ref, rtol=0.02)
    np.testing.assert_allclose(f, ref, rtol=1e-3)  # and in fact much closer


@pytest.mark.parametrize("area_m2", [0.5e-4, 3e-4])
def test_lip_radiation_adds_the_baffled_piston_end_correction(area_m2):
    """With radiation and wall losses the resonances follow a tube lengthened by 8a/(3 pi)
    (the inertance of a piston in a baffle), to within 2 %."""
    af = tract.uniform(0.17, area_m2, DZ)
    a = np.sqrt(area_m2 / np.pi)
    f = tract.resonances(af, SR)[:4]
    ref = np.array([(2 * k - 1) * C / (4 * (af.length_m + 8 * a / (3 * np.pi))) for k in range(1, 5)])
    np.testing.assert_allclose(f, ref, rtol=0.02)


@pytest.mark.published
def test_story2008_i_resonances():
    """Story (2008) /i/: F1 250-350 Hz, F2 2000-2500 Hz (the paper lists 263 and 2111 Hz)."""
    f = tract.resonances(tract.load("i"), SR)
    assert 250 <= f[0] <= 350 and 2000 <= f[1] <= 2500, f[:3]
    np.testing.assert_allclose(f[:2], [263, 2111], rtol=0.05)


def test_lossless_closed_tract_conserves_energy():
    res = tract.impulse_response(tract.load("aa"), SR, 30000, lips="closed", lossless=True)
    e = res["stored"][10:]
    assert e[0] > 0
    np.testing.assert_allclose(e, e[0], rtol=1e-12)


def test_losses_dissipate_energy():
    res = tract.impulse_response(tract.load("aa"), SR, 30000, lips="closed")
    e = res["stored"][10:]
    assert np.all(np.diff(e) <= 1e-30) and e[-1] < 0.01 * e[0]


def test_scatter_kernel_matches_junction_equations(rng):
    area = rng.uniform(0.2e-4, 5e-4, 37)
    refl = np.empty_like(area)
    TK.reflection_coefficients(area, refl)
    alpha = rng.uniform(0.99, 1.0, area.size)
    out_w, in_w = rng.normal(size=area.size), rng.normal(size=area.size)
    co = TK.split_coefficients(refl, alpha)
    for n in (area.size, area.size - 1):  # odd and even numbers of sections
        o_w, i_w = out_w[:n].copy(), in_w[:n].copy()
        w = TK.split_waves(o_w, i_w)
        c = TK.split_coefficients(refl[:n], alpha[:n])
        for parity in (0, 1, 0, 1):
            o, i = o_w.copy(), i_w.copy()
            for j in range(2 if parity == 0 else 1, n, 2):
                o[j], i[j - 1] = kl_junction(alpha[j - 1] * o_w[j - 1], alpha[j] * i_w[j], area[j - 1], area[j])
            TK.scatter(w, c, n, parity)
            o_w, i_w = TK.merge_waves(w, n)
            np.testing.assert_allclose(o_w, o, rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(i_w, i, rtol=1e-12, atol=1e-14)
    assert co.shape == (4, (area.size + 1) // 2)


def test_glottal_flow_kernel_matches_a_bisection_solve(rng):
    for _ in range(300):
        a = 10 ** rng.uniform(-8, -3.7)
        args = (rng.normal(0, 800), rng.normal(0, 200), a, rng.uniform(0.3e-4, 3e-4), rng.uniform(0.3e-4, 3e-4),
                1.146, 350.0, 10 ** rng.uniform(0, 9) * rng.integers(0, 2))  # fmt: skip
        np.testing.assert_allclose(TK.glottal_flow(*args), flow_naive(*args), rtol=1e-10, atol=1e-15)


def test_flow_without_viscosity_is_titzes_formula():
    """r_visc = 0: U = (a c / kt)[-a/A* + sqrt((a/A*)^2 + Q)] (Titze 1984 eq. 31)."""
    a, As, Ae, rho, c, dp = 0.1e-4, 2.5e-4, 0.5e-4, 1.146, 350.0, 400.0
    q = a / Ae
    kt = 1 - 2 * q * (1 - q)
    Q = 4 * kt * dp / (rho * c**2)
    Astar = As * Ae / (As + Ae)
    ref = a * c / kt * (-a / Astar + np.sqrt((a / Astar) ** 2 + Q))
    np.testing.assert_allclose(TK.glottal_flow(dp, 0.0, a, As, Ae, rho, c, 0.0), ref, rtol=1e-12)


def test_resampling_keeps_length_and_volume():
    af = tract.load("i")
    r = af.resampled(DZ)
    assert abs(r.length_m - af.length_m) <= DZ / 2
    np.testing.assert_allclose(np.mean(r.area_m2), np.mean(af.area_m2), rtol=1e-12)


def test_unknown_preset_lists_the_available_ones():
    with pytest.raises(tract.ParameterError, match=r"unknown area-function preset 'xx'; available: aa, ae, .* i, ih"):
        tract.load("xx")


def test_every_shipped_preset_loads():
    for name in tract.available():
        af = tract.load(name)
        assert af.area_m2.size > 20 and af.source
