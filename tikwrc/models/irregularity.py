"""Rail irregularity profiles f(x) (m, positive up) along the track, and the PSDs they come from.

numpy only. A profile is evaluated wherever a wheel is: on the approach rail, the bridge and the
exit rail. Three kinds:

- :class:`SineProfile`: ``f(x) = Σ a_j sin(2π x/λ_j + φ_j)`` (paper Eq. 12), exact;
- :class:`GridProfile`: values and slopes on a uniform grid, cubic Hermite in between — a
  measured profile, or a many-term profile tabulated once so that a wheel's lookup costs the
  same whatever the number of terms;
- random profiles drawn from a PSD by the spectral representation (:func:`random_profile`).

**PSD convention** (all models below convert to it explicitly): one-sided, in angular
wavenumber Ω (rad/m); ``S(Ω)`` in m²/(rad/m), so that ``σ² = ∫₀^∞ S(Ω) dΩ``. A one-sided PSD
``G(n)`` per cycle/m converts as ``S(Ω) = G(Ω/2π) / (2π)``. A spectral line of amplitude ``a``
carries variance ``a²/2``, so a band of variance ``v`` gets ``a = √(2 v)`` (``√(4 S ΔΩ)`` is the
two-sided convention's amplitude and doubles the variance).
"""

from __future__ import annotations

import abc
import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tikwrc.base.errors import TikwrcError
from tikwrc.base.registry import Registry
from tikwrc.base.threads import one_blas_thread

#: spectral lines of a random profile when none is given (tabulated, so the kernels' cost is flat)
DEFAULT_TERMS = 2000

#: Up to this many sine terms the kernels sum the sines at every wheel and step; beyond it the
#: profile is tabulated. Measured by scripts/bench_irregularity.py (400 wheels, time per step):
#: equal at 1–4 terms, sines 1.15× slower at 8, 2.6× at 64, 55× at 2000; the grid is flat.
SINE_TERMS_MAX = 4
#: Grid step of a tabulated profile, as a fraction of its shortest wavelength: cubic Hermite with
#: exact slopes then interpolates a sine to (2π/24)⁴/384 ≈ 1.2e-5 of its amplitude.
POINTS_PER_WAVELENGTH = 24


class ProfileError(TikwrcError, ValueError):
    """A profile that cannot serve the run (bad table, or too short for the track)."""


# --------------------------------------------------------------------------------------------
# profiles


@dataclass(frozen=True)
class SineProfile:
    """``f(x) = Σ a_j sin(2π x / λ_j + φ_j)`` (paper Eq. 12); no terms is the smooth rail.

    amplitudes (m), wavelengths (m), phases (rad): arrays of equal length.
    """

    amplitudes: np.ndarray
    wavelengths: np.ndarray
    phases: np.ndarray

    def __post_init__(self) -> None:
        for name in ("amplitudes", "wavelengths", "phases"):
            object.__setattr__(self, name, np.ascontiguousarray(np.atleast_1d(getattr(self, name)), dtype=float))
        if not (len(self.amplitudes) == len(self.wavelengths) == len(self.phases)):
            raise ValueError("amplitudes, wavelengths and phases must have equal lengths")
        if np.any(self.wavelengths <= 0.0):
            raise ValueError("wavelengths must be > 0")

    @property
    def n_terms(self) -> int:
        return len(self.amplitudes)

    @property
    def wavenumbers(self) -> np.ndarray:
        """Angular wavenumbers 2π/λ (rad/m)."""
        return 2.0 * np.pi / self.wavelengths

    def _evaluate(self, x: np.ndarray, derivative: bool) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        out = np.zeros(x.shape)
        k, a, phi = self.wavenumbers, self.amplitudes, self.phases
        flat = out.reshape(-1)
        xf = x.reshape(-1)
        chunk = max(1, 2_000_000 // max(self.n_terms, 1))
        for start in range(0, len(xf), chunk):
            arg = xf[start:start + chunk, None] * k + phi
            flat[start:start + chunk] = (np.cos(arg) @ (a * k)) if derivative else (np.sin(arg) @ a)
        return out

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self._evaluate(x, derivative=False)

    def slope(self, x: np.ndarray) -> np.ndarray:
        """df/dx (m/m)."""
        return self._evaluate(x, derivative=True)

    def on_grid(self, x0: float, dx: float, n: int, block: int = 256) -> tuple[np.ndarray, np.ndarray]:
        """Values and slopes at ``x0 + j dx``, j < n, in blocks of ``block`` points: at point r
        of a block starting at x_m, ``sin(θ_m + k r dx) = sin θ_m cos(k r dx) + cos θ_m sin(k r dx)``
        (θ_m = k x_m + φ), so every block is two matrix products of the same (block, terms)
        tables of cos(k r dx) and sin(k r dx) with the blocks' (terms, blocks) sines and cosines —
        one product over all blocks at once, as exact as the terms summed one by one (measured
        1.5e-14 of the peak against them on 12,000 points of a 2,000-line profile; 6x faster than
        rotating each block by the last). One BLAS thread: the same numbers on any machine."""
        k, a = self.wavenumbers, self.amplitudes
        rows = max(min(block, n), 1)
        offsets = np.outer(dx * np.arange(rows), k)
        cos_r, sin_r = np.cos(offsets), np.sin(offsets)
        theta = np.outer(k, x0 + dx * rows * np.arange(-(-n // rows))) + self.phases[:, None]
        cos_m, sin_m = np.cos(theta), np.sin(theta)
        ak = (a * k)[:, None]
        with one_blas_thread():
            f = sin_r @ (a[:, None] * cos_m) + cos_r @ (a[:, None] * sin_m)
            df = cos_r @ (ak * cos_m) - sin_r @ (ak * sin_m)
        return f.T.reshape(-1)[:n], df.T.reshape(-1)[:n]

    def terms(self) -> np.ndarray:
        """(n_terms, 3) table ``[amplitude, wavenumber, phase]`` for the kernels."""
        return np.ascontiguousarray(np.stack([self.amplitudes, self.wavenumbers, self.phases], axis=-1).reshape(-1, 3))

    def scaled(self, factor: float) -> SineProfile:
        """The same profile with every amplitude times ``factor``."""
        return SineProfile(self.amplitudes * factor, self.wavelengths, self.phases)

    @property
    def shortest_wavelength(self) -> float:
        return float(self.wavelengths.min()) if self.n_terms else math.inf

    @property
    def standard_deviation(self) -> float:
        """√(Σ a²/2) (m): the profile's ensemble (and long-record) standard deviation."""
        return float(np.sqrt(0.5 * np.sum(self.amplitudes**2)))


@dataclass(frozen=True)
class GridProfile:
    """A profile tabulated on ``x_j = x0 + j dx``: values ``f`` (m) and slopes ``df`` (m/m),
    cubic Hermite in between (C¹). Defined on ``[x0, x0 + (n-1) dx]`` only."""

    x0: float
    dx: float
    f: np.ndarray
    df: np.ndarray
    source: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "f", np.ascontiguousarray(self.f, dtype=float))
        object.__setattr__(self, "df", np.ascontiguousarray(self.df, dtype=float))
        if self.dx <= 0.0 or len(self.f) < 2 or len(self.f) != len(self.df):
            raise ValueError("a grid profile needs dx > 0 and at least two points of f and df")

    @property
    def x_end(self) -> float:
        return self.x0 + (len(self.f) - 1) * self.dx

    def covers(self, x_lo: float, x_hi: float) -> bool:
        return self.x0 <= x_lo + 1e-9 and x_hi <= self.x_end + 1e-9

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        s = (x - self.x0) / self.dx
        j = np.clip(np.floor(s).astype(np.int64), 0, len(self.f) - 2)
        t = np.clip(s - j, 0.0, 1.0)
        t2, t3 = t * t, t * t * t
        return ((2 * t3 - 3 * t2 + 1) * self.f[j] + (t3 - 2 * t2 + t) * self.dx * self.df[j]
                + (-2 * t3 + 3 * t2) * self.f[j + 1] + (t3 - t2) * self.dx * self.df[j + 1])

    def scaled(self, factor: float) -> GridProfile:
        """The same profile times ``factor``."""
        return GridProfile(self.x0, self.dx, self.f * factor, self.df * factor, self.source)

    def table(self) -> np.ndarray:
        """(n, 2) table ``[f, df/dx]`` for the kernels."""
        return np.ascontiguousarray(np.stack([self.f, self.df], axis=-1))


Profile = SineProfile | GridProfile


def smooth() -> SineProfile:
    """The smooth rail, f = 0."""
    return SineProfile(np.zeros(0), np.zeros(0), np.zeros(0))


def tabulate(profile: SineProfile, x_lo: float, x_hi: float, dx: float | None = None) -> GridProfile:
    """Tabulate a sum of sines on ``[x_lo, x_hi]`` (values and exact slopes)."""
    if dx is None:
        dx = profile.shortest_wavelength / POINTS_PER_WAVELENGTH
    n = max(int(math.ceil((x_hi - x_lo) / dx)) + 1, 2)
    f, df = profile.on_grid(x_lo, dx, n)
    return GridProfile(x0=x_lo, dx=dx, f=f, df=df, source="tabulated sines")


def for_kernels(profile: Profile, x_lo: float, x_hi: float) -> Profile:
    """The profile as the solvers evaluate it: few sines stay sines, many are tabulated over the
    track the wheels travel, ``[x_lo, x_hi]``. Both solvers see the same function."""
    if isinstance(profile, SineProfile) and profile.n_terms > SINE_TERMS_MAX:
        return tabulate(profile, x_lo, x_hi)
    return profile


def measured_profile(path: Path) -> GridProfile:
    """A measured profile from a CSV with columns ``x`` and ``f`` (m), x increasing.

    Interpolated by a cubic spline (scipy), resampled to a uniform grid at half the finest
    spacing of the data.
    """
    from scipy.interpolate import CubicSpline

    x, f = read_columns(path, ("x", "f"))
    if len(x) < 4:
        raise ProfileError(f"{path}: needs at least 4 rows of (x, f), found {len(x)}")
    if np.any(np.diff(x) <= 0.0):
        raise ProfileError(f"{path}: x must increase strictly")
    spline = CubicSpline(x, f)
    dx = 0.5 * float(np.min(np.diff(x)))
    n = int(math.floor((x[-1] - x[0]) / dx)) + 1
    grid = x[0] + dx * np.arange(n)
    return GridProfile(x0=float(x[0]), dx=dx, f=spline(grid), df=spline(grid, 1), source=str(path))


def read_columns(path: Path, names: tuple[str, ...]) -> tuple[np.ndarray, ...]:
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            reader = csv.reader(row for row in handle if row.strip() and not row.lstrip().startswith("#"))
            header = [h.strip() for h in next(reader)]
            rows = [row for row in reader]
    except OSError as err:
        raise ProfileError(f"{path}: cannot read ({err.strerror})") from None
    except StopIteration:
        raise ProfileError(f"{path}: empty file") from None
    missing = [n for n in names if n not in header]
    if missing:
        raise ProfileError(f"{path}: needs columns {', '.join(names)}; the header has {', '.join(header)}")
    idx = [header.index(n) for n in names]
    try:
        data = np.array([[float(row[i]) for i in idx] for row in rows])
    except (ValueError, IndexError) as err:
        raise ProfileError(f"{path}: a row is not numeric ({err})") from None
    if data.size == 0:
        raise ProfileError(f"{path}: no data rows")
    bad = np.flatnonzero(~np.all(np.isfinite(data), axis=1))
    if len(bad):
        raise ProfileError(f"{path}: data row {bad[0] + 1} ({', '.join(rows[bad[0]])}) is not finite"
                           + (f", and {len(bad) - 1} more" if len(bad) > 1 else ""))
    return tuple(data[:, j] for j in range(len(names)))


# --------------------------------------------------------------------------------------------
# PSD models (one-sided, S(Ω) in m²/(rad/m), Ω in rad/m)


@dataclass(frozen=True)
class PSDModel(abc.ABC):
    """A one-sided vertical-profile PSD: ``S(Ω)`` (m²/(rad/m)) at angular wavenumber Ω (rad/m)."""

    name: str
    description: str
    source: str
    parameters: dict = field(default_factory=dict)

    @abc.abstractmethod
    def __call__(self, omega: np.ndarray) -> np.ndarray:
        """S(Ω) in m²/(rad/m)."""


@dataclass(frozen=True)
class FRAPSD(PSDModel):
    """US FRA track classes, vertical profile (Hamid & Yang, 1981; as used by Garg & Dukkipati,
    *Dynamics of Railway Vehicle Systems*, 1984, and Zhai, *Vehicle–Track Coupled Dynamics*):
    ``S(Ω) = k A_v Ω_c² / (Ω² (Ω² + Ω_c²))`` in cm²/(rad/m), with ``k = 0.25``, ``A_v`` in
    cm²·rad/m and Ω, Ω_c in rad/m; converted here to m²/(rad/m) (×1e-4).

    Trap: some codes use ``2π A_v Ω_c²/(…)`` with the same A_v table — 8π times this level.
    """

    a_v: float = 0.0       # cm²·rad/m
    omega_c: float = 0.8245  # rad/m
    k: float = 0.25

    def __call__(self, omega: np.ndarray) -> np.ndarray:
        w = np.asarray(omega, dtype=float)
        return 1e-4 * self.k * self.a_v * self.omega_c**2 / (w**2 * (w**2 + self.omega_c**2))


@dataclass(frozen=True)
class GermanPSD(PSDModel):
    """German high-speed track spectra, vertical profile (DB; as quoted by Guo, Xia, De Roeck &
    Liu, Comput. Struct. 112–113 (2012) 205–216): ``S(Ω) = A_v Ω_c² / ((Ω² + Ω_r²)(Ω² + Ω_c²))``
    in m²/(rad/m), ``A_v`` in m²·rad/m, Ω, Ω_c, Ω_r in rad/m."""

    a_v: float = 0.0       # m²·rad/m
    omega_c: float = 0.8246  # rad/m
    omega_r: float = 0.0206  # rad/m

    def __call__(self, omega: np.ndarray) -> np.ndarray:
        w = np.asarray(omega, dtype=float)
        return self.a_v * self.omega_c**2 / ((w**2 + self.omega_r**2) * (w**2 + self.omega_c**2))


@dataclass(frozen=True)
class ISO8608PSD(PSDModel):
    """ISO 8608:1995 road classes A–H: ``G_d(n) = G_d(n0) (n / n0)^(-w)``, one-sided per
    cycle/m (m³), n in cycles/m, ``n0 = 0.1`` cycle/m, ``w = 2``, ``G_d(n0)`` the class's
    geometric mean. Converted: ``S(Ω) = G_d(Ω/2π) / (2π)``."""

    g_d0: float = 0.0      # m³ = m²/(cycle/m)
    n0: float = 0.1        # cycle/m
    w: float = 2.0

    def __call__(self, omega: np.ndarray) -> np.ndarray:
        n = np.asarray(omega, dtype=float) / (2.0 * np.pi)
        return self.g_d0 * (n / self.n0) ** (-self.w) / (2.0 * np.pi)


@dataclass(frozen=True)
class TablePSD(PSDModel):
    """A user PSD table, interpolated log-log. ``omega`` (rad/m) and ``s`` (m²/(rad/m)) after
    conversion from the CSV's units (see :func:`psd_from_csv`)."""

    omega: np.ndarray = field(default_factory=lambda: np.zeros(0))
    s: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __call__(self, omega: np.ndarray) -> np.ndarray:
        w = np.asarray(omega, dtype=float)
        if np.any(w < self.omega[0] * (1 - 1e-12)) or np.any(w > self.omega[-1] * (1 + 1e-12)):
            raise ProfileError(f"{self.source}: the table covers {self.omega[0]:.4g} … {self.omega[-1]:.4g} rad/m; "
                               f"asked for {w.min():.4g} … {w.max():.4g} rad/m")
        return np.exp(np.interp(np.log(w), np.log(self.omega), np.log(self.s)))


def _fra(cls: int, a_v: float) -> FRAPSD:
    return FRAPSD(name=f"fra-{cls}", description=f"US FRA track class {cls}, vertical profile",
                  source="Hamid & Yang (1981); Garg & Dukkipati (1984)",
                  parameters={"A_v": f"{a_v} cm²·rad/m", "Ω_c": "0.8245 rad/m", "k": "0.25"}, a_v=a_v)


def _german(level: str, a_v: float) -> GermanPSD:
    return GermanPSD(name=f"german-{level}", description=f"German high-speed track, {level} interference",
                     source="DB spectra, as in Guo et al., Comput. Struct. 112-113 (2012)",
                     parameters={"A_v": f"{a_v:g} m²·rad/m", "Ω_c": "0.8246 rad/m", "Ω_r": "0.0206 rad/m"}, a_v=a_v)


def _iso(cls: str, g_d0_micro: float) -> ISO8608PSD:
    return ISO8608PSD(name=f"iso-{cls.lower()}", description=f"ISO 8608 road class {cls}",
                      source="ISO 8608:1995, Table 1 (geometric mean)",
                      parameters={"G_d(n0)": f"{g_d0_micro:g}e-6 m³", "n0": "0.1 cycle/m", "w": "2"},
                      g_d0=g_d0_micro * 1e-6)


#: FRA A_v (cm²·rad/m) per class; Ω_c = 0.8245 rad/m for all (Hamid & Yang 1981)
_FRA_AV = {1: 1.2107, 2: 1.0181, 3: 0.6816, 4: 0.5376, 5: 0.2095, 6: 0.0339}
#: German A_v (m²·rad/m): low interference 4.032e-7, high interference 1.080e-6
_GERMAN_AV = {"low": 4.032e-7, "high": 1.080e-6}
#: ISO 8608 G_d(n0) geometric means (1e-6 m³) per class
_ISO_GD = {"A": 16, "B": 64, "C": 256, "D": 1024, "E": 4096, "F": 16384, "G": 65536, "H": 262144}

PSD_MODELS: Registry[PSDModel] = Registry("PSD model", {
    **{f"fra-{c}": _fra(c, a) for c, a in _FRA_AV.items()},
    **{f"german-{lvl}": _german(lvl, a) for lvl, a in _GERMAN_AV.items()},
    **{f"iso-{c.lower()}": _iso(c, g) for c, g in _ISO_GD.items()},
}, error=ProfileError)


def psd_model(name: str) -> PSDModel:
    """A PSD model by name; the error lists the valid names."""
    return PSD_MODELS.lookup(name)


#: accepted CSV headers of a user PSD table and their conversion to (Ω rad/m, S m²/(rad/m))
PSD_TABLE_UNITS = {
    ("wavenumber_rad_per_m", "psd_m2_per_rad_per_m"): (1.0, 1.0),
    ("frequency_cycles_per_m", "psd_m2_per_cycle_per_m"): (2.0 * np.pi, 1.0 / (2.0 * np.pi)),
}


def psd_from_csv(path: Path) -> TablePSD:
    """A one-sided PSD table from CSV: columns ``wavenumber_rad_per_m, psd_m2_per_rad_per_m``
    or ``frequency_cycles_per_m, psd_m2_per_cycle_per_m`` (converted to rad/m)."""
    for columns, (to_omega, to_s) in PSD_TABLE_UNITS.items():
        try:
            n, s = read_columns(path, columns)
        except ProfileError as err:
            if "needs columns" in str(err):
                continue
            raise
        omega, s = n * to_omega, s * to_s
        if len(omega) < 2 or np.any(np.diff(omega) <= 0.0) or np.any(omega <= 0.0) or np.any(s <= 0.0):
            raise ProfileError(f"{path}: wavenumbers must be positive and increasing, PSD values positive")
        return TablePSD(name=Path(path).stem, description=f"user table {path}", source=str(path), omega=omega, s=s)
    accepted = " or ".join(", ".join(c) for c in PSD_TABLE_UNITS)
    raise ProfileError(f"{path}: a PSD table needs the columns {accepted}")


# --------------------------------------------------------------------------------------------
# spectral representation


def band_variance(psd: PSDModel, omega_lo: float, omega_hi: float, bins: int = 256) -> float:
    """∫ S dΩ over [omega_lo, omega_hi] (m²): 8-point Gauss–Legendre on ``bins`` log-spaced bins."""
    return float(np.sum(_bin_variances(psd, np.geomspace(omega_lo, omega_hi, bins + 1))))


def _bin_variances(psd: PSDModel, edges: np.ndarray, points: int = 8) -> np.ndarray:
    nodes, weights = np.polynomial.legendre.leggauss(points)
    lo, hi = np.log(edges[:-1]), np.log(edges[1:])
    u = 0.5 * (hi - lo)[:, None] * nodes + 0.5 * (hi + lo)[:, None]
    omega = np.exp(u)
    # dΩ = Ω du
    return np.sum(weights * psd(omega) * omega, axis=1) * 0.5 * (hi - lo)


def spectral_lines(psd: PSDModel, wavelength_min: float, wavelength_max: float,
                   terms: int) -> tuple[np.ndarray, np.ndarray]:
    """Wavenumbers (rad/m) and one-sided amplitudes (m) of ``terms`` spectral lines.

    The band ``[2π/λ_max, 2π/λ_min]`` is cut into ``terms`` log-spaced bins; each line sits at
    its bin's geometric centre and carries the bin's exact variance, ``a = √(2 ∫_bin S dΩ)``.
    (A midpoint rule on uniform bins underestimates a steep spectrum's variance: by 1.9 % for
    FRA over 1–120 m at 256 terms.)
    """
    edges = np.geomspace(2.0 * np.pi / wavelength_max, 2.0 * np.pi / wavelength_min, terms + 1)
    return np.sqrt(edges[:-1] * edges[1:]), np.sqrt(2.0 * _bin_variances(psd, edges))


def sample_phases(seed: int, sample: int, terms: int) -> np.ndarray:
    """Uniform phases in [0, 2π) for sample ``sample`` of study ``seed``.

    From ``SeedSequence(seed, spawn_key=(sample,))``: sample k is the same whatever else is drawn.
    """
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(sample,)))
    return rng.uniform(0.0, 2.0 * np.pi, terms)


def random_profile(psd: PSDModel, wavelength_min: float = 1.0, wavelength_max: float = 120.0, terms: int = DEFAULT_TERMS,
                   seed: int = 0, sample: int = 0) -> SineProfile:
    """Sample ``sample`` of the random profile of ``psd`` over the wavelength band (m)."""
    omega, amplitude = spectral_lines(psd, wavelength_min, wavelength_max, terms)
    return SineProfile(amplitudes=amplitude, wavelengths=2.0 * np.pi / omega, phases=sample_phases(seed, sample, terms))


def welch_psd(f: np.ndarray, dx: float, segment_length: float = 400.0) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch estimate of a profile sampled every ``dx`` (m): (Ω rad/m, S m²/(rad/m))."""
    from scipy import signal

    nperseg = min(len(f), int(round(segment_length / dx)))
    n, g = signal.welch(f, fs=1.0 / dx, nperseg=nperseg, detrend="constant")
    return 2.0 * np.pi * n[1:], g[1:] / (2.0 * np.pi)


# --------------------------------------------------------------------------------------------
# a drawn profile and its statistics (the ``tikwrc irregularity`` command)


@dataclass(frozen=True)
class ProfileDraw:
    """A profile sampled every ``dx`` (m) on ``x`` (m), with the target it was drawn from.

    ``target_std`` (m) is √(∫ S dΩ) over the band for a PSD draw, √(Σ a²/2) for sines, None for
    a measured profile. ``psd`` and ``band`` (λ_min, λ_max in m) are set for PSD draws.
    """

    x: np.ndarray
    f: np.ndarray
    dx: float
    label: str
    target_std: float | None
    psd: PSDModel | None = None
    band: tuple[float, float] | None = None
    scale: float = 1.0

    @property
    def std(self) -> float:
        """Standard deviation of the drawn profile about its mean (m)."""
        return float(np.std(self.f))

    def welch(self, segment_length: float = 400.0) -> tuple[np.ndarray, np.ndarray]:
        return welch_psd(self.f, self.dx, segment_length)

    def target_psd(self, omega: np.ndarray) -> np.ndarray:
        """The target S(Ω) (m²/(rad/m)), zero outside the band."""
        if self.psd is None or self.band is None:
            raise ValueError("a profile drawn without a target PSD has no target")
        lo, hi = 2 * np.pi / self.band[1], 2 * np.pi / self.band[0]
        inside = (omega >= lo) & (omega <= hi)
        return np.where(inside, self.scale**2 * self.psd(np.clip(omega, lo, hi)), 0.0)


def draw_psd_profile(psd: PSDModel, length: float, dx: float, wavelength_min: float = 1.0,
                     wavelength_max: float = 120.0, terms: int = DEFAULT_TERMS, seed: int = 0, sample: int = 0,
                     scale: float = 1.0) -> ProfileDraw:
    """Sample ``sample`` of ``psd``'s random profile on [0, length] every ``dx`` (m)."""
    profile = random_profile(psd, wavelength_min, wavelength_max, terms, seed, sample).scaled(scale)
    x = dx * np.arange(int(math.floor(length / dx)) + 1)
    target = scale * math.sqrt(band_variance(psd, 2 * np.pi / wavelength_max, 2 * np.pi / wavelength_min))
    return ProfileDraw(x=x, f=profile(x), dx=dx, label=f"{psd.name}, seed {seed}, sample {sample}",
                       target_std=target, psd=psd, band=(wavelength_min, wavelength_max), scale=scale)
