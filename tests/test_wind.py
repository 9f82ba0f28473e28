"""sitl.wind against the analytic MIL-F-8785C forms.

The Dryden intensities, scales and spectra are written out again here from the spec rather than
imported, so a wrong formula in the module cannot also be the reference.
"""
from __future__ import annotations

import functools
import math
import random

import numpy as np
import pytest
from scipy.signal import welch

from sitl.wind import TURBULENCE_W20, Gust, WindModel

FT = 0.3048
H_M = 50.0
V_MPS = 18.0
W20 = TURBULENCE_W20["moderate"]


def dryden_low_altitude(h_m: float, w20: float) -> tuple[float, float, float, float, float, float]:
    """(sigma_u, sigma_v, sigma_w, L_u, L_v, L_w) in SI, MIL-F-8785C low altitude."""
    h = min(max(h_m / FT, 10.0), 1000.0)
    d = 0.177 + 0.000823 * h
    sigma_w = 0.1 * w20
    sigma_u = sigma_w / d ** 0.4
    l_u = h / d ** 1.2 * FT
    return sigma_u, sigma_u, sigma_w, l_u, l_u, h * FT


def phi_longitudinal(omega, sigma, scale, v):
    return sigma ** 2 * (2.0 * scale / (math.pi * v)) / (1.0 + (scale * omega / v) ** 2)


def phi_transverse(omega, sigma, scale, v):
    x = (scale * omega / v) ** 2
    return sigma ** 2 * (scale / (math.pi * v)) * (1.0 + 3.0 * x) / (1.0 + x) ** 2


@functools.lru_cache(maxsize=None)
def turbulence_record(dt: float, n: int, seed: int = 7) -> np.ndarray:
    """n steps of turbulence at H_M, V_MPS, heading north, so (N, E, D) is (u, v, w)."""
    step = WindModel(random.Random(seed), w20_mps=W20).step
    return np.array([step(k * dt, dt, H_M, V_MPS, 0.0) for k in range(n)])


# Same record length in samples, same Welch segment length in seconds (about 82 s).
RECORDS = {0.005: (2 ** 19, 2 ** 14), 0.02: (2 ** 19, 2 ** 12)}
# Bands well above the Welch resolution (0.077 rad/s) and well below the Nyquist frequency
# (157 rad/s at dt = 0.02), where aliasing of the sampled spectrum stays under about 2 %.
CHECK_OMEGAS = {0.005: (1.0, 3.0, 10.0, 30.0), 0.02: (1.0, 3.0, 10.0, 20.0)}


def test_steady_from_uses_meteorological_convention():
    n, e, d = WindModel.steady_from(10.0, 270.0)
    assert abs(n) < 1e-12 and abs(e - 10.0) < 1e-12 and d == 0.0  # from the west blows east
    n, e, d = WindModel.steady_from(10.0, 0.0)
    assert abs(n + 10.0) < 1e-12 and abs(e) < 1e-12  # from the north blows south
    n, e, d = WindModel.steady_from(4.0, 90.0, down_mps=-1.5)
    assert abs(n) < 1e-12 and abs(e + 4.0) < 1e-12 and d == -1.5


@pytest.mark.parametrize("dt", sorted(RECORDS))
def test_dryden_psd_matches_analytic(dt):
    n, nperseg = RECORDS[dt]
    x = turbulence_record(dt, n)
    f_hz, p_hz = welch(x, fs=1.0 / dt, nperseg=nperseg, axis=0)
    # One-sided: integral of p_hz df is the variance, so per rad/s divide by 2 pi.
    omega, p_rad = 2.0 * np.pi * f_hz, p_hz / (2.0 * np.pi)
    su, sv, sw, lu, lv, lw = dryden_low_altitude(H_M, W20)
    analytic = np.stack([phi_longitudinal(omega, su, lu, V_MPS),
                         phi_transverse(omega, sv, lv, V_MPS),
                         phi_transverse(omega, sw, lw, V_MPS)], axis=1)
    for w0 in CHECK_OMEGAS[dt]:
        band = (omega >= w0 / 1.4) & (omega <= w0 * 1.4)
        assert band.sum() >= 5
        ratio = (p_rad[band] / analytic[band]).mean(axis=0)
        assert np.all(np.abs(ratio - 1.0) < 0.25), f"omega={w0} rad/s: PSD/Phi (u, v, w) = {ratio}"


@pytest.mark.parametrize("dt", sorted(RECORDS))
def test_dryden_std_matches_sigma(dt):
    # With the spectrum's high-frequency asymptote (which goes as sigma^2 / L) this pins L too.
    x = turbulence_record(dt, RECORDS[dt][0])
    su, sv, sw, *_ = dryden_low_altitude(H_M, W20)
    rel = x.std(axis=0) / np.array([su, sv, sw])
    assert np.all(np.abs(rel - 1.0) < 0.10), f"std/sigma (u, v, w) = {rel}"


def test_turbulence_components_rotate_with_heading():
    psi = 0.7
    north = WindModel(random.Random(3), w20_mps=W20)
    turned = WindModel(random.Random(3), w20_mps=W20)
    c, s = math.cos(psi), math.sin(psi)
    for k in range(500):
        u, v, w = north.step(k * 0.01, 0.01, H_M, V_MPS, 0.0)
        n, e, d = turned.step(k * 0.01, 0.01, H_M, V_MPS, psi)
        assert abs(n - (u * c - v * s)) < 1e-12
        assert abs(e - (u * s + v * c)) < 1e-12
        assert abs(d - w) < 1e-12


def test_turbulence_is_frozen_in_distance_flown():
    # Twice the airspeed at half the step covers the same stretch of the spatial field.
    slow = WindModel(random.Random(5), w20_mps=W20)
    fast = WindModel(random.Random(5), w20_mps=W20)
    for k in range(2000):
        a = slow.step(k * 0.01, 0.01, H_M, 15.0, 0.0)
        b = fast.step(k * 0.005, 0.005, H_M, 30.0, 0.0)
        assert max(abs(p - q) for p, q in zip(a, b)) < 1e-12


def test_step_increments_follow_dryden_correlation_as_flight_conditions_change():
    # Dryden autocorrelations in distance xi: u sigma^2 e^(-xi/L), v and w
    # sigma^2 (1 - xi/(2L)) e^(-xi/L), so one step of V dt has mean squared increment
    # 2 (R(0) - R(V dt)). Changing airspeed, height and dt mid-run must move all three at once.
    m = WindModel(random.Random(11), w20_mps=W20)
    segments = [(18.0, 50.0, 0.01), (6.0, 120.0, 0.02), (25.0, 20.0, 0.005)]
    t = 0.0
    for v, h, dt in segments:
        x = []
        for _ in range(30000):
            x.append(m.step(t, dt, h, v, 0.0))
            t += dt
        inc2 = (np.diff(np.array(x), axis=0) ** 2).mean(axis=0)
        su, sv, sw, lu, lv, lw = dryden_low_altitude(h, W20)
        r = v * dt
        expected = 2.0 * np.array([su ** 2 * (1.0 - math.exp(-r / lu)),
                                   sv ** 2 * (1.0 - (1.0 - r / (2 * lv)) * math.exp(-r / lv)),
                                   sw ** 2 * (1.0 - (1.0 - r / (2 * lw)) * math.exp(-r / lw))])
        rel = inc2 / expected
        assert np.all(np.abs(rel - 1.0) < 0.05), f"V={v} h={h} dt={dt}: increment ratio {rel}"


def _varied_run(seed: int, model: WindModel | None = None) -> list[tuple[float, float, float]]:
    m = model or WindModel(random.Random(seed), steady_ned=(2.0, -1.0, 0.0), w20_mps=W20,
                           gusts=(Gust(1.0, 20.0, (0.0, 3.0, 1.0)),))
    out = []
    for k in range(3000):
        t = k * 0.01
        out.append(m.step(t, 0.01, 20.0 + 30.0 * math.sin(0.1 * t), 17.0 + math.cos(0.3 * t),
                          0.05 * t))
    return out


def test_same_seed_is_bit_identical_and_other_seed_differs():
    a, b, c = _varied_run(42), _varied_run(42), _varied_run(43)
    assert a == b
    assert a != c


def test_reset_and_reseed_replays_the_run():
    rng = random.Random(42)
    m = WindModel(rng, steady_ned=(2.0, -1.0, 0.0), w20_mps=W20,
                  gusts=(Gust(1.0, 20.0, (0.0, 3.0, 1.0)),))
    first = _varied_run(0, m)
    m.reset()
    assert m.turbulence_ned == (0.0, 0.0, 0.0)
    rng.seed(42)
    assert _varied_run(0, m) == first


def test_no_turbulence_draws_nothing_and_returns_steady_exactly():
    rng = random.Random(42)
    before = rng.getstate()
    steady = (3.0, -4.0, 0.5)
    m = WindModel(rng, steady_ned=steady, w20_mps=0.0)
    for k in range(1000):
        assert m.step(k * 0.01, 0.01, 5.0 * k, 10.0 + 0.01 * k, 0.001 * k) == steady
    assert rng.getstate() == before
    assert m.turbulence_ned == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("airspeed, dt", [(18.0, 0.01), (9.0, 0.03)])
def test_gust_follows_one_minus_cosine_in_distance(airspeed, dt):
    start, d_m, amp, steady = 2.0, 36.0, (1.0, 5.0, -2.0), (1.0, 2.0, 0.0)
    m = WindModel(random.Random(1), steady_ned=steady, gusts=(Gust(start, d_m, amp),))
    peak_t = start + d_m / airspeed
    end_t = start + 2.0 * d_m / airspeed
    saw_peak = False
    for k in range(int((end_t + 1.0) / dt)):
        t_end = (k + 1) * dt
        wind = m.step(k * dt, dt, 50.0, airspeed, 0.3)
        x = airspeed * (t_end - start)
        if t_end <= start or x > 2.0 * d_m:
            assert wind == steady  # exactly nothing before the start or after the gust
            continue
        shape = 0.5 * (1.0 - math.cos(math.pi * x / d_m))
        for got, s, a in zip(wind, steady, amp):
            assert abs(got - (s + shape * a)) < 1e-9
        if abs(t_end - peak_t) < 1e-9:
            saw_peak = True
            assert all(abs(got - (s + a)) < 1e-9 for got, s, a in zip(wind, steady, amp))
    assert saw_peak


@pytest.mark.parametrize("make, name", [
    (lambda: WindModel(random.Random(0), w20_mps=float("nan")), "w20_mps"),
    (lambda: WindModel(random.Random(0), w20_mps=float("inf")), "w20_mps"),
    (lambda: WindModel(random.Random(0), w20_mps=-1.0), "w20_mps"),
    (lambda: WindModel(random.Random(0), steady_ned=(0.0, float("nan"), 0.0)), "steady_ned"),
    (lambda: WindModel(random.Random(0), wingspan_m=-0.9), "wingspan_m"),
    (lambda: Gust(0.0, -5.0, (1.0, 0.0, 0.0)), "length_m"),
    (lambda: Gust(0.0, 0.0, (1.0, 0.0, 0.0)), "length_m"),
    (lambda: Gust(float("nan"), 5.0, (1.0, 0.0, 0.0)), "start_s"),
    (lambda: Gust(0.0, 5.0, (1.0, float("inf"), 0.0)), "amplitude_ned"),
    (lambda: WindModel.steady_from(float("nan"), 0.0), "speed_mps"),
    (lambda: WindModel.steady_from(-3.0, 0.0), "speed_mps"),
    (lambda: WindModel(random.Random(0)).step(0.0, 0.0, 50.0, 18.0, 0.0), "dt_s"),
    (lambda: WindModel(random.Random(0)).step(0.0, 0.01, 50.0, float("nan"), 0.0), "airspeed_mps"),
    (lambda: WindModel(random.Random(0)).step(0.0, 0.01, float("inf"), 18.0, 0.0),
     "altitude_agl_m"),
])
def test_bad_arguments_raise_value_error_naming_them(make, name):
    with pytest.raises(ValueError, match=name):
        make()
