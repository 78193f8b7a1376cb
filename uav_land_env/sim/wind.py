"""Wind at the drone: a steady mean, Dryden-like turbulence and 1-cosine discrete gusts.

The wind is the velocity of the air in the world ENU frame (m/s). It acts on the drone
only through the airframe's drag, which the simulation computes on the air-relative
velocity ``v_drone - v_wind``; the autopilot is never told the wind, so its velocity
loop has to reject the drag like PX4's does (the integrator absorbs the steady part).

Components, summed:

* **Mean wind**: ``mean_speed_mps`` (at the 6 m reference height) blowing TOWARD
  ``direction_rad`` (ENU, from east, counter-clockwise; ``0`` blows toward east, i.e. a
  westerly wind, ``pi / 2`` toward north). Speed and direction may be jittered once per
  episode.
* **Turbulence**: the low-altitude model of MIL-F-8785C / MIL-HDBK-1797 with each axis
  filtered by a first-order Gauss-Markov process, i.e. the Dryden longitudinal spectrum
  ``Phi(w) = sigma^2 (2 L / (pi V)) / (1 + (L w / V)^2)`` used for all three axes (the
  exact Dryden lateral and vertical spectra are second order; the first-order form keeps
  their variance and correlation time). Axes: ``u`` along the mean wind, ``v`` across it
  (horizontal, to its left), ``w`` up. The turbulence is a frozen field carried past the
  hovering drone by the mean wind (Taylor's hypothesis), so the correlation time of axis
  ``i`` is ``L_i / V`` with ``V = max(mean speed, 1 m/s)``. Intensities and length
  scales are either given or derived from the mean wind at 6 m (``W20``, the 20 ft wind)
  at ``turbulence_altitude_m`` ``h`` (in feet inside the formulas)::

      sigma_w = 0.1 W20            sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4
      L_w = h                      L_u = L_v = h / (0.177 + 0.000823 h)^1.2

  At 6 m and 5 m/s mean wind: sigma_u = sigma_v = 0.97 m/s, sigma_w = 0.5 m/s,
  L_u = L_v = 43 m, L_w = 6 m (correlation times 8.6 s and 1.2 s).
* **Discrete gusts**: the 1-cosine shape ``A / 2 (1 - cos(2 pi t' / D))`` for
  ``0 <= t' <= D``, peaking at ``A`` half way, along the mean wind direction (or along
  ``direction_rad`` with no mean wind). Gusts start at the scheduled ``gust_start_times_s``
  and, with ``gust_rate_per_min > 0``, at the times of a Poisson process; each draws its
  amplitude uniformly in ``gust_amplitude_mps``. "Gusts to 8 m/s" over a 5 m/s mean is
  ``gust_amplitude_mps: [3, 3]``. Overlapping gusts add up.
* **Shear** (optional): with ``shear_exponent > 0`` the horizontal wind scales with the
  power law ``(max(z, 0.5 m) / 6 m) ** shear_exponent`` of the drone's height ``z``
  (1/7 is open terrain), so the wind weakens close to the ground and the pad.

Randomness: :meth:`WindField.reset` takes the episode's wind generator (a child of the
env's, so wind never shifts the other random draws); one seed gives one wind history. The
field is stepped once per control step and held over its physics substeps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uav_land_env.validation import check_range, check_vector

#: Height at which the mean wind is specified (the 20 ft of the MIL-spec ``W20``).
REFERENCE_HEIGHT_M = 6.0
_FEET_PER_M = 1.0 / 0.3048
_MIN_ADVECTION_SPEED_MPS = 1.0  # keeps the correlation time finite in calm air
_MIN_SHEAR_HEIGHT_M = 0.5
_MAX_WIND_MPS = 30.0


@dataclass(frozen=True)
class WindConfig:
    """The wind of every episode (default: calm air, no turbulence, no gusts).

    Attributes:
        mean_speed_mps: mean wind speed at 6 m, in ``[0, 30]``.
        mean_speed_jitter_mps: half-width of a uniform per-episode jitter of that speed
            (the result is clipped at 0).
        direction_rad: direction the mean wind blows TOWARD, ENU (from east,
            counter-clockwise), in ``[-pi, pi]``.
        direction_jitter_rad: half-width of a uniform per-episode jitter of the direction,
            in ``[0, pi]`` (``pi``: any direction).
        turbulence: switch the Dryden-like turbulence on.
        turbulence_intensity_mps: ``(sigma_u, sigma_v, sigma_w)``, each in ``[0, 10]``;
            ``None`` derives them from the mean wind (module docstring).
        turbulence_length_scale_m: ``(L_u, L_v, L_w)``, each in ``[0.5, 2000]``; ``None``
            derives them from ``turbulence_altitude_m``.
        turbulence_altitude_m: height ``h`` of the derived intensities and length scales,
            in ``[1, 300]`` (the low-altitude model's range).
        gust_amplitude_mps: ``(min, max)`` peak speed a gust adds to the wind, each in
            ``[0, 30]``; every gust draws one uniformly.
        gust_duration_s: duration ``D`` of one 1-cosine gust, in ``(0, 60]``.
        gust_start_times_s: scheduled gust starts since the episode start (any order).
        gust_rate_per_min: mean number of random (Poisson) gusts per minute, in ``[0, 60]``.
        shear_exponent: power-law exponent of the wind profile, in ``[0, 1]``; 0 is the
            same wind at every height.
    """

    mean_speed_mps: float = 0.0
    mean_speed_jitter_mps: float = 0.0
    direction_rad: float = 0.0
    direction_jitter_rad: float = 0.0
    turbulence: bool = False
    turbulence_intensity_mps: tuple[float, float, float] | None = None
    turbulence_length_scale_m: tuple[float, float, float] | None = None
    turbulence_altitude_m: float = REFERENCE_HEIGHT_M
    gust_amplitude_mps: tuple[float, float] = (0.0, 0.0)
    gust_duration_s: float = 2.0
    gust_start_times_s: tuple[float, ...] = ()
    gust_rate_per_min: float = 0.0
    shear_exponent: float = 0.0

    def __post_init__(self) -> None:
        check_range("wind.mean_speed_mps", self.mean_speed_mps, 0.0, _MAX_WIND_MPS)
        check_range("wind.mean_speed_jitter_mps", self.mean_speed_jitter_mps, 0.0, _MAX_WIND_MPS)
        check_range("wind.direction_rad", self.direction_rad, -math.pi, math.pi)
        check_range("wind.direction_jitter_rad", self.direction_jitter_rad, 0.0, math.pi)
        if not isinstance(self.turbulence, bool):
            raise TypeError(f"wind.turbulence must be true or false, got {self.turbulence!r}")
        if self.turbulence_intensity_mps is not None:
            object.__setattr__(self, "turbulence_intensity_mps", check_vector(
                "wind.turbulence_intensity_mps", self.turbulence_intensity_mps, 3, 0.0, 10.0
            ))
        if self.turbulence_length_scale_m is not None:
            object.__setattr__(self, "turbulence_length_scale_m", check_vector(
                "wind.turbulence_length_scale_m", self.turbulence_length_scale_m, 3, 0.5, 2000.0
            ))
        check_range("wind.turbulence_altitude_m", self.turbulence_altitude_m, 1.0, 300.0)
        low, high = check_vector(
            "wind.gust_amplitude_mps", self.gust_amplitude_mps, 2, 0.0, _MAX_WIND_MPS
        )
        if low > high:
            raise ValueError(
                f"wind.gust_amplitude_mps must be (min, max) with min <= max, got {(low, high)}"
            )
        object.__setattr__(self, "gust_amplitude_mps", (low, high))
        check_range("wind.gust_duration_s", self.gust_duration_s, 0.0, 60.0, low_inclusive=False)
        times = self.gust_start_times_s
        if isinstance(times, (str, bytes)) or not isinstance(times, (list, tuple)):
            raise TypeError(f"wind.gust_start_times_s must be a list of times, got {times!r}")
        object.__setattr__(self, "gust_start_times_s", tuple(sorted(
            check_range(f"wind.gust_start_times_s[{i}]", t, 0.0, 1e6) for i, t in enumerate(times)
        )))
        check_range("wind.gust_rate_per_min", self.gust_rate_per_min, 0.0, 60.0)
        check_range("wind.shear_exponent", self.shear_exponent, 0.0, 1.0)

    @property
    def has_gusts(self) -> bool:
        """Whether any gust can happen (a non-zero amplitude and a schedule or a rate)."""
        scheduled = bool(self.gust_start_times_s) or self.gust_rate_per_min > 0.0
        return scheduled and self.gust_amplitude_mps[1] > 0.0

    @property
    def is_calm(self) -> bool:
        """True when every episode has no wind at all (the simulation then skips it)."""
        mean = self.mean_speed_mps > 0.0 or self.mean_speed_jitter_mps > 0.0
        intensity = self.turbulence_intensity_mps
        turbulent = self.turbulence and (mean or (intensity is not None and any(intensity)))
        return not (mean or turbulent or self.has_gusts)


def dryden_low_altitude(
    mean_speed_at_6m_mps: float, altitude_m: float
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """``((sigma_u, sigma_v, sigma_w) m/s, (L_u, L_v, L_w) m)`` of the MIL-F-8785C
    low-altitude model at ``altitude_m`` for a 20 ft (6 m) wind of ``mean_speed_at_6m_mps``."""
    h_ft = altitude_m * _FEET_PER_M
    base = 0.177 + 0.000823 * h_ft
    sigma_w = 0.1 * mean_speed_at_6m_mps
    sigma_uv = sigma_w / base**0.4
    length_uv_m = (h_ft / base**1.2) / _FEET_PER_M
    return (sigma_uv, sigma_uv, sigma_w), (length_uv_m, length_uv_m, altitude_m)


def one_minus_cosine_gust_mps(elapsed_s: float, amplitude_mps: float, duration_s: float) -> float:
    """Speed of a 1-cosine gust ``elapsed_s`` after its start (0 outside ``[0, duration]``)."""
    if elapsed_s < 0.0 or elapsed_s > duration_s:
        return 0.0
    return 0.5 * amplitude_mps * (1.0 - math.cos(2.0 * math.pi * elapsed_s / duration_s))


class WindField:
    """The wind of one episode; :meth:`reset`, then :meth:`step` once per control step.

    ``velocity_enu_mps`` is the wind at the drone after the last reset or step.
    """

    def __init__(self, config: WindConfig) -> None:
        if not isinstance(config, WindConfig):
            raise TypeError(f"config must be a WindConfig, got {type(config).__name__}")
        self.config = config
        self.velocity_enu_mps = (0.0, 0.0, 0.0)
        self.time_s = 0.0
        self.mean_speed_mps = 0.0
        self.direction_rad = config.direction_rad
        self.turbulence_sigma_mps = (0.0, 0.0, 0.0)
        self.turbulence_length_scale_m = (1.0, 1.0, 1.0)
        self._turbulence_uvw = np.zeros(3)
        self._turbulent = False
        self._filter_dt_s = math.nan
        self._filter = (np.zeros(3), np.zeros(3))
        self._gusts: list[tuple[float, float]] = []  # (start_s, amplitude_mps)
        self._next_random_gust_s = math.inf
        self._turbulence_rng: np.random.Generator | None = None
        self._gust_rng: np.random.Generator | None = None

    def reset(self, rng: np.random.Generator, height_m: float = REFERENCE_HEIGHT_M) -> None:
        """Start an episode: draw its mean wind, turbulence state and gusts from ``rng``."""
        c = self.config
        self.time_s = 0.0
        # Two streams, so that switching gusts on does not change the turbulence.
        turbulence_seed, gust_seed = rng.integers(0, 2**63, size=2)
        self._turbulence_rng = np.random.default_rng(int(turbulence_seed))
        self._gust_rng = np.random.default_rng(int(gust_seed))
        speed_jitter, direction_jitter = rng.uniform(-1.0, 1.0, size=2).tolist()
        self.mean_speed_mps = max(0.0, c.mean_speed_mps + c.mean_speed_jitter_mps * speed_jitter)
        direction = c.direction_rad + c.direction_jitter_rad * direction_jitter
        self.direction_rad = math.atan2(math.sin(direction), math.cos(direction))
        if c.turbulence:
            derived_sigma, derived_length = dryden_low_altitude(
                self.mean_speed_mps, c.turbulence_altitude_m
            )
            self.turbulence_sigma_mps = c.turbulence_intensity_mps or derived_sigma
            self.turbulence_length_scale_m = c.turbulence_length_scale_m or derived_length
        else:
            self.turbulence_sigma_mps = (0.0, 0.0, 0.0)
        self._turbulent = any(sigma > 0.0 for sigma in self.turbulence_sigma_mps)
        self._filter_dt_s = math.nan
        # Start in the stationary distribution: statistics do not depend on time.
        self._turbulence_uvw = np.asarray(self.turbulence_sigma_mps) * (
            self._turbulence_rng.standard_normal(3)
        )
        low, high = c.gust_amplitude_mps
        self._gusts = [(start, float(self._gust_rng.uniform(low, high)))
                       for start in c.gust_start_times_s] if c.has_gusts else []
        self._next_random_gust_s = math.inf
        if c.has_gusts and c.gust_rate_per_min > 0.0:
            self._next_random_gust_s = self._gust_rng.exponential(60.0 / c.gust_rate_per_min)
        self.velocity_enu_mps = self._compose(height_m)

    @property
    def turbulence_time_constants_s(self) -> tuple[float, float, float]:
        """Correlation time ``L / V`` of each turbulence axis (u, v, w)."""
        speed = max(self.mean_speed_mps, _MIN_ADVECTION_SPEED_MPS)
        return tuple(length / speed for length in self.turbulence_length_scale_m)

    def step(self, dt_s: float, height_m: float = REFERENCE_HEIGHT_M) -> tuple[float, float, float]:
        """Advance ``dt_s`` seconds; return the ENU wind (m/s) at a drone ``height_m`` up."""
        if self._turbulence_rng is None:
            raise RuntimeError("WindField.step() called before reset(rng)")
        self.time_s += dt_s
        if self._turbulent:
            if dt_s != self._filter_dt_s:
                # Exact discretisation of each first-order filter: the variance stays
                # sigma^2 whatever the step.
                phi = np.exp(-dt_s / np.asarray(self.turbulence_time_constants_s))
                gain = np.asarray(self.turbulence_sigma_mps) * np.sqrt(1.0 - phi * phi)
                self._filter = (phi, gain)
                self._filter_dt_s = dt_s
            phi, gain = self._filter
            noise = self._turbulence_rng.standard_normal(3)
            self._turbulence_uvw = phi * self._turbulence_uvw + gain * noise
        c = self.config
        while self.time_s >= self._next_random_gust_s:
            low, high = c.gust_amplitude_mps
            self._gusts.append((self._next_random_gust_s, float(self._gust_rng.uniform(low, high))))
            self._next_random_gust_s += self._gust_rng.exponential(60.0 / c.gust_rate_per_min)
        if self._gusts:
            end = self.time_s - c.gust_duration_s
            self._gusts = [gust for gust in self._gusts if gust[0] >= end]
        self.velocity_enu_mps = self._compose(height_m)
        return self.velocity_enu_mps

    def gust_speed_mps(self) -> float:
        """Speed the active gusts add along the mean wind direction now."""
        duration = self.config.gust_duration_s
        return sum(one_minus_cosine_gust_mps(self.time_s - start, amplitude, duration)
                   for start, amplitude in self._gusts)

    def _compose(self, height_m: float) -> tuple[float, float, float]:
        u, v, w = (float(x) for x in self._turbulence_uvw)
        along = self.mean_speed_mps + self.gust_speed_mps() + u
        cos_d, sin_d = math.cos(self.direction_rad), math.sin(self.direction_rad)
        east = along * cos_d - v * sin_d
        north = along * sin_d + v * cos_d
        exponent = self.config.shear_exponent
        if exponent > 0.0:
            profile = (max(height_m, _MIN_SHEAR_HEIGHT_M) / REFERENCE_HEIGHT_M) ** exponent
            east, north = east * profile, north * profile
        return (east, north, w)
