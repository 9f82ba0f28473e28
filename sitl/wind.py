"""Wind: steady wind, Dryden turbulence and discrete gusts after MIL-F-8785C.

Spec: MIL-F-8785C section 3.7 (atmospheric disturbances), low-altitude model (h < 1000 ft), as
restated in MIL-HDBK-1797 and in Beard & McLain, "Small Unmanned Aircraft", section 4.4.

Turbulence intensities and scales, with h the height above ground in feet clamped to [10, 1000]
(the forms are singular at h -> 0, and above 1000 ft the spec moves to its medium/high-altitude
model, which is not modelled here). W20 is the wind speed at 20 ft:

    sigma_w = 0.1 W20,     sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4
    L_w = h,               L_u = L_v = h / (0.177 + 0.000823 h)^1.2

Dryden spectra, one-sided in rad/s, each integrating to sigma^2 over [0, inf), V the airspeed:

    Phi_u(w) = sigma_u^2 (2 L_u / (pi V)) / (1 + (L_u w / V)^2)
    Phi_v(w) = sigma_v^2 (L_v / (pi V)) (1 + 3 (L_v w / V)^2) / (1 + (L_v w / V)^2)^2  (Phi_w alike)

which are unit white noise through the shaping filters, with T = L / V,

    H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + T_u s)
    H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) T_v s) / (1 + T_v s)^2       (H_w alike).

Frozen field (Taylor's hypothesis): the turbulence is a spatial field the aircraft flies through
at its airspeed, so a step advances each filter by the distance flown in units of its scale,
theta = V dt / L. The components u (along the heading), v (to the right) and w (down) are taken in
heading-aligned body axes, as in MIL-HDBK-1797 and Beard & McLain, and rotated to NED through the
heading alone. V is clamped to >= 1 m/s so the scales stay finite on the ground.

Discretisation: each filter is realised in state space with its states scaled to unit stationary
variance and the output multiplied by sigma (so a change of height rescales the turbulence at
once). u is first order (an Ornstein-Uhlenbeck process); v and w are a cascade of two equal lags
z1' = -z1 + sqrt(2) n, z2' = -z2 + z1 (time in units of T), output
sigma (sqrt(3) z1 + (1 - sqrt(3)) z2) / sqrt(2). Each step applies the exact transition matrix
exp(A theta) and adds noise with the exact covariance int_0^theta exp(A s) B B' exp(A' s) ds
(Van Loan), drawn through its Cholesky factor. The samples thus have exactly the continuous
autocovariance at the sample instants for any dt: the variance is right at any dt and the spectrum
is the continuous one aliased into [0, pi/dt]. No white-noise variance has to be matched to dt, so
no factor of pi or 1/dt appears. The states start from their stationary distribution, drawn on
the first step, so there is no spin-up transient. Each step calls rng.gauss five times, in the
order u, v, v, w, w (ten on the first step after construction or reset()). With W20 = 0 there are
no draws at all.

Gusts: the MIL-F-8785C discrete "1-cosine" gust, in the distance x flown since start_s:

    v(x) = A/2 (1 - cos(pi x / d_m))   for 0 <= x <= 2 d_m, and 0 otherwise.

d_m is the spec's ramp length: the gust rises to its peak A at x = d_m. It then falls back down
the mirror-image ramp and is zero again from x = 2 d_m on. The spec's single ramp would hold A
forever, which is a change of steady wind, not a gust. x accumulates the same clamped airspeed
as the turbulence, so a gust always runs to completion.
"""
from __future__ import annotations

import math
import random
from dataclasses import dataclass

from .copying import deepcopy_object
from .jit import jit

FT_M = 0.3048
# W20 (wind speed at 20 ft) for the MIL-F-8785C low-altitude intensity levels: 15, 30, 45 kt.
TURBULENCE_W20 = {"light": 7.7, "moderate": 15.4, "severe": 23.1}

_H_MIN_FT = 10.0
_H_MAX_FT = 1000.0
_V_MIN_MPS = 1.0
# Output weights of the unit-variance (z1, z2) realisation of the v and w filters.
_K1 = math.sqrt(1.5)
_K2 = (1.0 - math.sqrt(3.0)) / math.sqrt(2.0)
_PI = math.pi


def _real(name: str, value: object) -> float:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return x


def _vec3(name: str, value: object) -> tuple[float, float, float]:
    try:
        items = tuple(value)  # type: ignore[arg-type]
    except TypeError:
        raise ValueError(f"{name} must be a 3-vector (N, E, D), got {value!r}") from None
    if len(items) != 3:
        raise ValueError(f"{name} must have 3 components (N, E, D), got {len(items)}")
    return (_real(f"{name}[0]", items[0]), _real(f"{name}[1]", items[1]),
            _real(f"{name}[2]", items[2]))


def parse_wind(text: str) -> tuple[float, float, float]:
    """SPEED,FROM_DEG[,TURBULENCE_W20] (m/s, deg, m/s), as every command line takes the wind."""
    try:
        parts = [float(v) for v in text.split(",")]
    except ValueError:
        parts = []
    if (len(parts) not in (2, 3) or not all(math.isfinite(v) for v in parts) or parts[0] < 0
            or (len(parts) == 3 and parts[2] < 0)):
        raise ValueError(f"--wind {text!r}: expected SPEED,FROM_DEG[,TURBULENCE_W20] (m/s, deg, m/s)")
    return (parts[0], parts[1], parts[2] if len(parts) == 3 else 0.0)


@jit  # twice per wind step (in _dryden_step), with a series loop
def _step_coeffs(theta: float) -> tuple[float, float, float, float]:
    """exp(-theta) and the Cholesky factor (c11, c21, c22) of one step's noise covariance.

    For unit-variance states the covariance is Q11 = P(1, 2 theta), Q12 = P(2, 2 theta) / 2 and
    Q22 = P(3, 2 theta) / 2, where P(n, x) is the regularised lower incomplete gamma function;
    the first-order u filter uses c11 alone. Steps are usually tiny against the scale
    (theta ~ 1e-4), where 1 - e^-x (1 + x + ...) cancels catastrophically, so small x uses the
    all-positive series P(n, x) = e^-x sum_{k>=n} x^k / k!.
    """
    x = 2.0 * theta
    ex = math.exp(-x)
    q11 = -math.expm1(-x)
    if x < 1.0:
        term = x * x * x / 6.0
        tail = term
        k = 3
        while term > 1e-17 * tail:
            k += 1
            term *= x / k
            tail += term
        p3 = ex * tail
        p2 = p3 + ex * 0.5 * x * x
    else:
        p2 = 1.0 - ex * (1.0 + x)
        p3 = 1.0 - ex * (1.0 + x + 0.5 * x * x)
    c11 = math.sqrt(q11)
    c21 = 0.5 * p2 / c11 if c11 > 0.0 else 0.0
    c22 = math.sqrt(max(0.5 * p3 - c21 * c21, 0.0))
    return math.exp(-theta), c11, c21, c22


@jit  # every wind step: one compiled call instead of some forty Python float operations
def _dryden_step(z, sigma_w: float, dt_s: float, altitude_agl_m: float, v: float, heading_rad: float, n):
    """The three filters advanced over one step (module docstring): from the unit-variance states
    z = (zu, zv1, zv2, zw1, zw2) and this step's unit draws n (u, v, v, w, w), returns (the new
    states, the turbulence in NED)."""
    h_ft = altitude_agl_m / FT_M
    if h_ft < _H_MIN_FT:
        h_ft = _H_MIN_FT
    elif h_ft > _H_MAX_FT:
        h_ft = _H_MAX_FT
    p04 = (0.177 + 0.000823 * h_ft) ** 0.4
    sigma_uv = sigma_w / p04
    l_w = h_ft * FT_M
    l_uv = l_w / (p04 * p04 * p04)
    dist = v * dt_s
    th, w_th = dist / l_uv, dist / l_w
    z_u, z_v1, z_v2, z_w1, z_w2 = z
    n_u, xa, xb, ya, yb = n
    a, c11, c21, c22 = _step_coeffs(th)
    zu = a * z_u + c11 * n_u
    zv2 = a * (th * z_v1 + z_v2) + c21 * xa + c22 * xb
    zv1 = a * z_v1 + c11 * xa
    a, c11, c21, c22 = _step_coeffs(w_th)
    zw2 = a * (w_th * z_w1 + z_w2) + c21 * ya + c22 * yb
    zw1 = a * z_w1 + c11 * ya
    u = sigma_uv * zu
    lat = sigma_uv * (_K1 * zv1 + _K2 * zv2)
    c = math.cos(heading_rad)
    s = math.sin(heading_rad)
    return (zu, zv1, zv2, zw1, zw2), (u * c - lat * s, u * s + lat * c, sigma_w * (_K1 * zw1 + _K2 * zw2))


@dataclass(frozen=True)
class Gust:
    """MIL-F-8785C discrete 1-cosine gust.

    Peaks at amplitude_ned once length_m has been flown since start_s; zero again after 2 length_m.
    """

    start_s: float
    length_m: float    # gust length d_m (ramp over distance flown)
    amplitude_ned: tuple[float, float, float]  # peak gust velocity, NED, m/s

    def __post_init__(self) -> None:
        object.__setattr__(self, "start_s", _real("start_s", self.start_s))
        length = _real("length_m", self.length_m)
        if length <= 0.0:
            raise ValueError(f"length_m must be > 0, got {self.length_m!r}")
        object.__setattr__(self, "length_m", length)
        object.__setattr__(self, "amplitude_ned", _vec3("amplitude_ned", self.amplitude_ned))

    def velocity_at(self, distance_m: float) -> tuple[float, float, float]:
        """Gust velocity (NED, m/s) once distance_m has been flown since start_s."""
        if not 0.0 <= distance_m <= 2.0 * self.length_m:
            return (0.0, 0.0, 0.0)
        k = 0.5 * (1.0 - math.cos(_PI * distance_m / self.length_m))
        a = self.amplitude_ned
        return (k * a[0], k * a[1], k * a[2])


class WindModel:
    """Total wind in NED: steady + discrete gusts + Dryden turbulence, advanced by step()."""

    def __init__(self, rng: random.Random, steady_ned=(0.0, 0.0, 0.0), w20_mps: float = 0.0,
                 gusts: tuple[Gust, ...] = (), wingspan_m: float = 0.9):
        if not isinstance(rng, random.Random):
            raise TypeError(f"rng must be a random.Random instance, got {type(rng).__name__}")
        self._rng = rng
        self._steady = _vec3("steady_ned", steady_ned)
        w20 = _real("w20_mps", w20_mps)
        if w20 < 0.0:
            raise ValueError(f"w20_mps must be >= 0, got {w20_mps!r}")
        self._w20 = w20
        self._sigma_w = 0.1 * w20
        try:
            gusts = tuple(gusts)
        except TypeError:
            raise ValueError(f"gusts must be a tuple of Gust, got {gusts!r}") from None
        for i, g in enumerate(gusts):
            if not isinstance(g, Gust):
                raise ValueError(f"gusts[{i}] must be a Gust, got {type(g).__name__}")
        self._gusts = gusts
        span = _real("wingspan_m", wingspan_m)
        if span <= 0.0:
            raise ValueError(f"wingspan_m must be > 0, got {wingspan_m!r}")
        # Only the rotational gust terms (p, q, r) of MIL-F-8785C depend on the span. They are not
        # produced yet; the span is kept so the call signature does not change when they are.
        self._wingspan = span
        self.reset()

    def __deepcopy__(self, memo) -> "WindModel":
        return deepcopy_object(self, memo)

    def reset(self) -> None:
        """Forget turbulence and gust progress. The rng is untouched: reseed it to replay a run."""
        self._started = False
        self._zu = 0.0
        self._zv1 = self._zv2 = 0.0
        self._zw1 = self._zw2 = 0.0
        self._turb = (0.0, 0.0, 0.0)
        self._gust_x = [0.0] * len(self._gusts)

    @property
    def steady_ned(self) -> tuple[float, float, float]:
        return self._steady

    def set_steady(self, steady_ned) -> None:
        """A new steady wind (SIM_WIND_SPD, SIM_WIND_DIR), in the value of the next step."""
        self._steady = _vec3("steady_ned", steady_ned)

    def set_w20(self, w20_mps: float) -> None:
        """A new turbulence intensity (SIM_WIND_TURB) from the next step; the filters' states,
        scaled to unit variance, carry on (their first draw when turbulence starts)."""
        w20 = _real("w20_mps", w20_mps)
        if w20 < 0.0:
            raise ValueError(f"w20_mps must be >= 0, got {w20_mps!r}")
        self._w20, self._sigma_w = w20, 0.1 * w20
        if w20 == 0.0:
            self._turb = (0.0, 0.0, 0.0)

    @property
    def turbulence_ned(self) -> tuple[float, float, float]:
        """Turbulence part (NED, m/s) of the last value step() returned."""
        return self._turb

    @property
    def w20_mps(self) -> float:
        return self._w20

    @property
    def gusts(self) -> tuple[Gust, ...]:
        return self._gusts

    @property
    def wingspan_m(self) -> float:
        return self._wingspan

    @staticmethod
    def steady_from(speed_mps: float, from_deg: float,
                    down_mps: float = 0.0) -> tuple[float, float, float]:
        """Meteorological convention: wind FROM from_deg (0 = from north blows towards south)."""
        speed = _real("speed_mps", speed_mps)
        if speed < 0.0:
            raise ValueError(f"speed_mps must be >= 0, got {speed_mps!r}")
        a = math.radians(_real("from_deg", from_deg))
        # + 0.0 turns -0.0 into 0.0, so exact cardinal winds print cleanly.
        return (-speed * math.cos(a) + 0.0, -speed * math.sin(a) + 0.0,
                _real("down_mps", down_mps) + 0.0)

    def step(self, t_s: float, dt_s: float, altitude_agl_m: float, airspeed_mps: float,
             heading_rad: float) -> tuple[float, float, float]:
        """Advance turbulence filters by dt and return total wind (steady + gusts + turbulence)
        in NED at time t_s + dt_s."""
        # One sum catches any NaN/inf; name the culprit only on the slow path.
        if not (math.isfinite(t_s + altitude_agl_m + airspeed_mps + heading_rad)
                and 0.0 < dt_s < math.inf):
            self._reject(t_s, dt_s, altitude_agl_m, airspeed_mps, heading_rad)
        v = airspeed_mps if airspeed_mps > _V_MIN_MPS else _V_MIN_MPS
        n, e, d = self._steady

        if self._gusts:
            t_end = t_s + dt_s
            xs = self._gust_x
            for i, g in enumerate(self._gusts):
                if t_end > g.start_s:
                    # Only the part of this step after the start counts towards the distance.
                    x = xs[i] + v * (t_end - (t_s if t_s > g.start_s else g.start_s))
                    xs[i] = x
                    gn, ge, gd = g.velocity_at(x)
                    n += gn
                    e += ge
                    d += gd

        if self._sigma_w > 0.0:
            tn, te, td = self._turbulence(dt_s, altitude_agl_m, v, heading_rad)
            self._turb = (tn, te, td)
            n += tn
            e += te
            d += td
        return (n, e, d)

    def _turbulence(self, dt_s: float, altitude_agl_m: float, v: float,
                    heading_rad: float) -> tuple[float, float, float]:
        g = self._rng.gauss
        if not self._started:
            # Stationary start: z1 ~ N(0, 1), z2 | z1 ~ N(z1 / 2, 1 / 4).
            self._zu = g()
            self._zv1 = g()
            self._zv2 = 0.5 * self._zv1 + 0.5 * g()
            self._zw1 = g()
            self._zw2 = 0.5 * self._zw1 + 0.5 * g()
            self._started = True
        # This step's draws, in the order u, v, v, w, w (the tuple is built left to right).
        z, turb = _dryden_step((self._zu, self._zv1, self._zv2, self._zw1, self._zw2), self._sigma_w, dt_s,
                               altitude_agl_m, v, heading_rad, (g(), g(), g(), g(), g()))
        self._zu, self._zv1, self._zv2, self._zw1, self._zw2 = z
        return turb

    @staticmethod
    def _reject(t_s: float, dt_s: float, altitude_agl_m: float, airspeed_mps: float,
                heading_rad: float) -> None:
        for name, value in (("t_s", t_s), ("altitude_agl_m", altitude_agl_m),
                            ("airspeed_mps", airspeed_mps), ("heading_rad", heading_rad)):
            _real(name, value)
        dt = _real("dt_s", dt_s)
        if dt <= 0.0:
            raise ValueError(f"dt_s must be > 0, got {dt_s!r}")
        # Finite one by one but the sum overflowed: magnitudes beyond any flight.
        raise ValueError("step arguments too large to be physical: "
                         f"t_s={t_s!r}, altitude_agl_m={altitude_agl_m!r}, "
                         f"airspeed_mps={airspeed_mps!r}, heading_rad={heading_rad!r}")
