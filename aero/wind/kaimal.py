"""IEC 61400-1 Ed.3 Kaimal full-field turbulence on a y-z grid (what TurbSim's IECKAI model does).

Spectra (IEC 61400-1 Ed.3, Annex B, one-sided, Hz):
    S_k(f) = 4 sigma_k^2 (L_k / V_hub) / (1 + 6 f L_k / V_hub)^(5/3),   k = u, v, w,
    sigma_v = 0.8 sigma_u, sigma_w = 0.5 sigma_u, sigma_u = TI * V_hub,
    Lambda_1 = 0.7 min(z_hub, 60 m), L_u = 8.1 Lambda_1, L_v = 2.7 Lambda_1, L_w = 0.66 Lambda_1;
the same sigma and spectrum at every grid point (IEC), mean profile by the power law (normal wind profile,
exponent 0.2). Spatial coherence: IEC exponential model for u, none for v and w (see ``coherence.py``).

Method (Veers 1988, Sandia SAND88-0152; TurbSim's implementation): at each frequency f_k = k / T
(k = 1 .. (nt-1)//2; no mean, no Nyquist term) every point gets the Fourier coefficient
    X_p(f_k) = sqrt(S(f_k) df) * sum_j L_pj(f_k) exp(i phi_jk),
L the Cholesky factor of the coherence matrix, phi independent uniform phases (deterministic amplitudes,
random phases, as TurbSim); an inverse real FFT gives a record that is exactly periodic with period
T = nt dt, whose time mean is exactly zero (so the hub mean is exactly the requested speed).

The hub point is put first in the Cholesky order. Its amplitude at each frequency is then exactly
sqrt(S df): its sample variance is the seed-independent sum of S df over the resolved band, which falls
short of sigma^2 because the band misses f < df/2 (for 380 s at 11.4 m/s about 13 %) and f > Nyquist.
``scaling="hub"`` (default) multiplies each component over the whole grid by sigma / (that sample std),
so the hub point's sample std equals the request exactly: TurbSim's ScaleIEC = 1 ("use hub scale
uniformly"; TurbSim has no default for it, its NREL example inputs use 0). ``scaling="none"`` is
ScaleIEC = 0: the spectrum at the resolved frequencies is exactly Kaimal and the sample TI is lower.
The price of exact TI on a short record: the resolved spectrum is raised by factor^2, for 380 s records
1.23 at 8 m/s, 1.17 at 11.4 m/s, 1.11 at 18 m/s (``meta["scale_factors"]``; tested in closed form);
records of an hour or more bring it within a few percent.
"""

from __future__ import annotations

import numpy as np

from ._checks import finite_in, int_in
from .coherence import correlated_unit_phasors
from .field import WindField
from .simple import MAX_WIND_MPS

#: sigma_k / sigma_u for k = u, v, w (IEC 61400-1 Ed.3, Annex B, Table B.1).
SIGMA_RATIOS = (1.0, 0.8, 0.5)
#: L_k / Lambda_1 for k = u, v, w (IEC 61400-1 Ed.3, Annex B, Table B.1).
LENGTH_RATIOS = (8.1, 2.7, 0.66)
#: L_c / Lambda_1, the coherence scale (IEC 61400-1 Ed.3, Annex B).
COHERENCE_SCALE_RATIO = 8.1
#: Largest field generated in one call (values per component); ~0.4 GB of float64 for u, v, w.
MAX_VALUES = 20_000_000


def turbulence_scale_parameter_m(hub_height_m: float) -> float:
    """Lambda_1 = 0.7 min(z_hub, 60 m) (IEC 61400-1 Ed.3, 6.3.1.3)."""
    return 0.7 * min(float(hub_height_m), 60.0)


def kaimal_psd(f_hz, sigma_mps: float, length_scale_m: float, mean_mps: float):
    """One-sided Kaimal spectrum (m^2/s^2/Hz): 4 sigma^2 (L/V) / (1 + 6 f L/V)^(5/3) (IEC Ed.3, B)."""
    f = np.asarray(f_hz, dtype=float)
    tl = length_scale_m / mean_mps
    return 4.0 * sigma_mps**2 * tl / (1.0 + 6.0 * f * tl) ** (5.0 / 3.0)


def kaimal_variance_below(f_hz, sigma_mps: float, length_scale_m: float, mean_mps: float):
    """Integral of ``kaimal_psd`` from 0 to ``f_hz`` (closed form): sigma^2 [1 - (1 + 6 f L/V)^(-2/3)]."""
    f = np.asarray(f_hz, dtype=float)
    return sigma_mps**2 * (1.0 - (1.0 + 6.0 * f * length_scale_m / mean_mps) ** (-2.0 / 3.0))


def _as_generator(seed) -> tuple[np.random.Generator, object]:
    if isinstance(seed, np.random.Generator):
        return seed, "generator"
    if seed is None:
        raise ValueError("seed must be given explicitly (an int >= 0 or a numpy Generator)")
    s = int_in("seed", seed, 0, 2**63 - 1)
    return np.random.default_rng(s), s


def kaimal_field(
    mean_mps: float,
    ti_percent: float,
    duration_s: float,
    dt_s: float = 0.05,
    seed=None,
    *,
    ny: int = 13,
    nz: int = 13,
    grid_width_m: float = 145.0,
    grid_height_m: float = 145.0,
    hub_height_m: float = 90.0,
    shear_exponent: float = 0.2,
    rotor_diameter_m: float = 126.0,
    scaling: str = "hub",
) -> WindField:
    """Generate an IEC 61400-1 Ed.3 Kaimal turbulent wind field (full scale, SI).

    mean_mps : mean hub-height wind speed V_hub, m/s, in (0, 100].
    ti_percent : turbulence intensity sigma_u / V_hub in percent, in (0, 100].
    duration_s, dt_s : record length and time step, s; duration must be a whole number of steps.
    seed : int >= 0 or numpy Generator (required: the field is random).
    ny, nz : odd numbers of grid points (3..101) laterally and vertically; the centre point is the hub.
    grid_width_m, grid_height_m : grid extent, m, centred on (y = 0, z = hub_height_m).
    shear_exponent : power-law exponent of the mean profile (IEC normal wind profile: 0.2).
    rotor_diameter_m : the grid must cover this rotor disk (and stay above ground); 0 skips the check.
    scaling : "hub" (hub-point sample std = request; TurbSim ScaleIEC=1) or "none" (ScaleIEC=0).
    Returns a periodic :class:`WindField` with ``meta`` holding the constants used and the scale factors.
    """
    mean = finite_in("mean_mps", mean_mps, 0.0, MAX_WIND_MPS, lo_open=True)
    ti = finite_in("ti_percent", ti_percent, 0.0, 100.0, lo_open=True)
    duration = finite_in("duration_s", duration_s, 0.0, None, lo_open=True)
    dt = finite_in("dt_s", dt_s, 0.0, None, lo_open=True)
    zhub = finite_in("hub_height_m", hub_height_m, 0.0, None, lo_open=True)
    alpha = finite_in("shear_exponent", shear_exponent, -1.0, 1.0)
    width = finite_in("grid_width_m", grid_width_m, 0.0, None, lo_open=True)
    height = finite_in("grid_height_m", grid_height_m, 0.0, None, lo_open=True)
    diameter = finite_in("rotor_diameter_m", rotor_diameter_m, 0.0, None)
    ny = int_in("ny", ny, 3, 101)
    nz = int_in("nz", nz, 3, 101)
    if ny % 2 == 0 or nz % 2 == 0:
        raise ValueError(f"ny and nz must be odd so that the grid centre is the hub point, got ny={ny}, nz={nz}")
    if scaling not in ("hub", "none"):
        raise ValueError(f"scaling must be 'hub' or 'none', got {scaling!r}")
    nt = int(round(duration / dt))
    if nt < 8 or abs(nt * dt - duration) > 1e-6 * duration:
        raise ValueError(
            f"duration_s must be a whole number (>= 8) of time steps dt_s: duration_s={duration:g}, dt_s={dt:g}"
        )
    if nt * ny * nz > MAX_VALUES:
        raise ValueError(
            f"field too large: nt*ny*nz = {nt * ny * nz} > {MAX_VALUES}; "
            f"shorten duration_s, raise dt_s or use fewer grid points"
        )
    z_bottom = zhub - 0.5 * height
    if not z_bottom > 0.0:
        raise ValueError(
            f"grid_height_m = {height:g} puts the grid bottom at {z_bottom:g} m: it must stay "
            f"above ground (grid_height_m < {2 * zhub:g} for hub_height_m = {zhub:g})"
        )
    radius = 0.5 * diameter
    if 0.5 * width < radius * (1 - 1e-12) or 0.5 * height < radius * (1 - 1e-12):
        raise ValueError(
            f"the grid ({width:g} m wide x {height:g} m high) does not cover the rotor "
            f"(rotor_diameter_m = {diameter:g}): grid_width_m and grid_height_m must be "
            f">= {diameter:g}"
        )
    rng, seed_label = _as_generator(seed)

    y = np.linspace(-0.5 * width, 0.5 * width, ny)
    z = zhub + np.linspace(-0.5 * height, 0.5 * height, nz)
    dy, dz = y[1] - y[0], z[1] - z[0]
    npts = ny * nz
    # Grid point p = iy * nz + iz (the WindField flat layout); Cholesky order puts the hub first.
    hub = (ny // 2) * nz + nz // 2
    order = np.concatenate(([hub], np.delete(np.arange(npts), hub)))
    iy, iz = np.divmod(order, nz)
    # Distances depend only on |d iy|, |d iz|: evaluate the coherence once per distinct pair.
    key = np.abs(iy[:, None] - iy[None, :]) * nz + np.abs(iz[:, None] - iz[None, :])
    ky, kz = np.divmod(np.arange(ny * nz), nz)
    dist_unique = np.hypot(ky * dy, kz * dz)

    lam1 = turbulence_scale_parameter_m(zhub)
    sigma_u = ti / 100.0 * mean
    sigmas = [r * sigma_u for r in SIGMA_RATIOS]
    lengths = [r * lam1 for r in LENGTH_RATIOS]
    coh_scale = COHERENCE_SCALE_RATIO * lam1

    nf = (nt - 1) // 2  # positive frequencies below Nyquist
    df = 1.0 / (nt * dt)
    freqs = df * np.arange(1, nf + 1)
    comps = []
    scale_factors = []
    for k in range(3):
        phases = rng.uniform(0.0, 2.0 * np.pi, size=(nf, npts))
        if k == 0:
            phasors = correlated_unit_phasors(freqs, dist_unique, key, phases, mean, coh_scale)
        else:
            phasors = np.exp(1j * phases)  # no coherence for v, w (TurbSim IEC default)
        amp = np.sqrt(kaimal_psd(freqs, sigmas[k], lengths[k], mean) * df)
        spec = np.zeros((nt // 2 + 1, npts), dtype=complex)
        # x_n = sum_k sqrt(2 S df) |.| cos(2 pi f_k t_n + .) needs X_k = (nt / 2) sqrt(2 S df) (.) in
        # numpy's irfft normalisation (x = (1/nt) sum X e^{+i...}); then E[x_p x_q] = sum S df Coh_pq.
        spec[1 : nf + 1] = (0.5 * nt * np.sqrt(2.0)) * amp[:, None] * phasors
        series = np.fft.irfft(spec, n=nt, axis=0)
        factor = 1.0
        if scaling == "hub":
            std_hub = float(np.std(series[:, 0]))
            factor = sigmas[k] / std_hub
            series *= factor
        scale_factors.append(factor)
        # back to the grid order: ``order`` is the hub, then every other point in turn, so grid[:, order] = series
        # is three block copies (a fancy-indexed scatter of the whole record costs ~3x more)
        grid = np.empty_like(series)
        grid[:, :hub] = series[:, 1 : hub + 1]
        grid[:, hub] = series[:, 0]
        grid[:, hub + 1 :] = series[:, hub + 1 :]
        comps.append(grid.reshape(nt, ny, nz))
    comps[0] += mean * (z / zhub) ** alpha  # power-law mean profile on u (same at every y)
    for c in comps:  # handed to the WindField as they are (an array read-only with its base is not copied)
        if isinstance(c.base, np.ndarray):
            c.base.flags.writeable = False
        c.flags.writeable = False

    meta = {
        "generator": "rthm_mj.aero.wind.kaimal_field (IEC 61400-1 Ed.3 Kaimal, Veers method)",
        "seed": seed_label,
        "ti_percent": ti,
        "shear_exponent": alpha,
        "sigma_mps": tuple(sigmas),
        "length_scales_m": tuple(lengths),
        "lambda1_m": lam1,
        "coherence_scale_m": coh_scale,
        "scaling": scaling,
        "scale_factors": tuple(scale_factors),
        "df_hz": df,
    }
    desc = (
        f"rthm-mj aero.wind: IEC 61400-1 Ed.3 Kaimal (as TurbSim IECKAI), U={mean:g} m/s, "
        f"TI={ti:g}%, shear={alpha:g}, seed={seed_label}, scaling={scaling}."
    )
    return WindField(comps[0], comps[1], comps[2], y, z, dt, zhub, mean, periodic=True, description=desc, meta=meta)
