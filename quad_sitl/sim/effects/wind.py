"""Wind: mean wind, first-order Gauss-Markov turbulence and random 1-cosine gusts.

The ``wind`` hook returns the air velocity in NED (m/s); the plant sums the wind of all
effects and forms the air-relative body velocity s.ua, s.va, s.wa = R^T (v - wind).
Wind alone exerts no force: it acts only through the effects that read the air-relative
velocity, ``rotor_drag`` and ``parasitic_drag``. Enable one of them with it.

Mean: ``direction_deg`` is where the wind comes FROM (ArduPilot SIM_WIND_DIR: 0 = from
north, 90 = from east, 180 = from south), so it blows toward direction + 180 deg:
    wn = -speed cos(dir),   we = -speed sin(dir),   wd = 0.

Turbulence (simulation only): per NED axis a first-order Gauss-Markov process with
standard deviation turb_m_s (horizontal) and VERTICAL_TURB_RATIO * turb_m_s (vertical)
and correlation time tc_s, exactly discretised:
    x_k+1 = a x_k + sqrt(1 - a^2) sigma n_k,  a = exp(-dt / tc),  n_k ~ N(0, 1)
started from its stationary distribution. It has a Dryden-like first-order spectrum,
not the Dryden shaping filters (no altitude/airspeed scaling of length and intensity).

Gusts (simulation only): 1-cosine gusts along the mean wind direction,
    g(tau) = gust_m_s / 2 * (1 - cos(2 pi tau / gust_period_s)),  0 <= tau < gust_period_s,
starting at random times: the gap from the end of one gust to the start of the next is
exponential with mean gust_interval_s.

Randomness comes from ``self.rng`` (a random.Random; random.Random(0) if None), so a seed
gives the same wind sequence. The hook is idempotent at a given time: state advances by
the snapshot time s.t_s, not by call count.

Analysis (array) mode returns only the mean wind: the turbulence and gust realisation of
a flight cannot be reconstructed from a log, so it stays in the residual as coloured
noise.
"""

from __future__ import annotations

import math
import random

from quad_sitl.sim.effects import register
from quad_sitl.sim.effects.base import FLOAT_MATH, Effect, EffectParam

_TWO_PI = 2.0 * math.pi


@register
class Wind(Effect):
    name = "wind"
    params = (
        EffectParam("speed_m_s", "m/s", 3.0, 0.0, 30.0, "mean wind speed"),
        EffectParam("direction_deg", "deg", 180.0, 0.0, 360.0,
                    "direction the wind comes FROM (ArduPilot SIM_WIND_DIR; 180 = from south)"),
        EffectParam("turb_m_s", "m/s", 0.5, 0.0, 10.0, "turbulence standard deviation, horizontal axes"),
        EffectParam("tc_s", "s", 1.0, 0.05, 60.0, "turbulence correlation time"),
        EffectParam("gust_m_s", "m/s", 1.0, 0.0, 20.0, "peak speed of a 1-cosine gust along the mean direction"),
        EffectParam("gust_period_s", "s", 2.0, 0.2, 30.0, "duration of one 1-cosine gust"),
        EffectParam("gust_interval_s", "s", 10.0, 1.0, 600.0, "mean gap between gusts (exponential)"),
    )
    channels = ("acc_x", "acc_y")
    excited_by = "hover with slow yaw rotations (a world-fixed force turning in the body frame), legs up/downwind"
    confused_with = ("rotor_drag", "parasitic_drag", "cg_offset", "tether")
    doc = ("air velocity NED = mean (from direction_deg) + Gauss-Markov turbulence + 1-cosine gusts; "
           "acts only through rotor_drag / parasitic_drag; array mode: mean only")

    VERTICAL_TURB_RATIO = 0.5

    def reset(self):
        if self.rng is None:
            self.rng = random.Random(0)
        g = self.rng.gauss
        # unit-variance turbulence states (scaled by turb_m_s on output)
        self._xn, self._xe, self._xd = g(0.0, 1.0), g(0.0, 1.0), g(0.0, 1.0)
        self._t_last = None
        self._gm_key = None
        self._gm_a = self._gm_b = 0.0
        self._gust_t0 = None
        self._next_gust = self.rng.expovariate(1.0 / self.gust_interval_s)

    def wind(self, s):
        d = math.radians(self.direction_deg)
        cn, ce = -math.cos(d), -math.sin(d)
        v = self.speed_m_s
        if s.xp is not FLOAT_MATH:
            return (v * cn, v * ce, 0.0)
        t = s.t_s
        tl = self._t_last
        self._t_last = t
        sig = self.turb_m_s
        if sig > 0.0 and tl is not None and t > tl:
            dt = t - tl
            key = (dt, self.tc_s)
            if key != self._gm_key:
                self._gm_key = key
                a = math.exp(-dt / self.tc_s)
                self._gm_a, self._gm_b = a, math.sqrt(1.0 - a * a)
            a, b = self._gm_a, self._gm_b
            g = self.rng.gauss
            self._xn = a * self._xn + b * g(0.0, 1.0)
            self._xe = a * self._xe + b * g(0.0, 1.0)
            self._xd = a * self._xd + b * g(0.0, 1.0)
        if self.gust_m_s > 0.0:
            v = v + self._gust(t)
        return (v * cn + sig * self._xn, v * ce + sig * self._xe, sig * self.VERTICAL_TURB_RATIO * self._xd)

    def _gust(self, t):
        """Gust speed at time t; advances the gust schedule (loop, not recursion: t may jump)."""
        while True:
            t0 = self._gust_t0
            if t0 is None:
                if t < self._next_gust:
                    return 0.0
                t0 = self._gust_t0 = self._next_gust
            period = self.gust_period_s
            tau = t - t0
            if tau < 0.0:
                return 0.0
            if tau < period:
                return 0.5 * self.gust_m_s * (1.0 - math.cos(_TWO_PI * tau / period))
            self._gust_t0 = None
            self._next_gust = t0 + period + self.rng.expovariate(1.0 / self.gust_interval_s)
