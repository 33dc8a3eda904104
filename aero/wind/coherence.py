"""IEC 61400-1 Ed.3 spatial coherence of the longitudinal wind and its factorisation (Veers 1988).

IEC 61400-1 Ed.3 (2005), Annex B (Kaimal spectrum and exponential coherence model):
    Coh(r, f) = exp(-12 * sqrt((f r / V_hub)^2 + (0.12 r / L_c)^2)),  L_c = 8.1 Lambda_1,
where Coh is the magnitude of the cross-spectrum divided by the auto-spectrum (not its square), r the
distance between the two points projected on the rotor plane, f the frequency (Hz) and V_hub the mean
hub-height speed. TurbSim's IECKAI uses exactly this for u (InCDec = 12, InCohB = 0.12 / L_c,
distances over UHub; TurbSim TSsubs.f90, CohSpecVMat) and identity coherence for v and w ("there is no
coherence defined for the v or w component of the IEC spectral models"), which is what we do too.

exp(-c r) with c > 0 is a positive-definite kernel in any dimension (exponential / Matern-1/2
covariance), so each coherence matrix has a Cholesky factor.
"""

from __future__ import annotations

import numpy as np

from . import veers_kernels

#: IEC coherence decrement a (Ed.3, Annex B).
IEC_COH_DECREMENT = 12.0
#: IEC coherence offset coefficient b in (b r / L_c) (Ed.3, Annex B).
IEC_COH_OFFSET = 0.12
#: Off-diagonal coherence below which a matrix is taken as the identity: its Cholesky factor then
#: differs from I by at most this (relative), far below the int16 quantisation of a .bts file (1.5e-5).
IDENTITY_TOL = 1e-12
#: Off-diagonal coherence eps below which the first-order factor L = I + strict_lower(C - I) is used:
#: L L^T = C + F F^T with |F F^T| <= P eps^2 (<= 1.7e-6 for 169 points), and the hub row stays exact.
FIRST_ORDER_TOL = 1e-4
NOT_POSITIVE_DEFINITE = (
    "the IEC coherence matrix is not numerically positive definite for this grid (points too close together); "
    "use a coarser grid"
)


def iec_coherence(f_hz, r_m, mean_mps: float, coherence_scale_m: float):
    """IEC Ed.3 exponential coherence (dimensionless) of u at frequency ``f_hz`` and separation ``r_m``.

    Arrays broadcast; ``mean_mps`` is the hub-height mean speed, ``coherence_scale_m`` is L_c (m)."""
    f = np.asarray(f_hz, dtype=float)
    r = np.asarray(r_m, dtype=float)
    return np.exp(-IEC_COH_DECREMENT * np.sqrt((f * r / mean_mps) ** 2 + (IEC_COH_OFFSET * r / coherence_scale_m) ** 2))


def batched_cholesky(mats: np.ndarray) -> np.ndarray:
    """Lower Cholesky factors of a stack of symmetric positive-definite matrices, (k, P, P) -> (k, P, P).

    Left-looking (Crout) column algorithm vectorised over the stack, numpy only: for column j,
    s = A[j:, j] - L[j:, :j] L[j, :j]^T, L[j, j] = sqrt(s[0]), L[j+1:, j] = s[1:] / L[j, j]. Same
    arithmetic as LAPACK's unblocked dpotf2; we avoid LAPACK here because a multithreaded BLAS calls
    thousands of 169 x 169 factorisations 10x slower than this loop on a loaded machine (measured).
    Raises ValueError if a matrix is not numerically positive definite."""
    a = np.ascontiguousarray(np.moveaxis(mats, 0, -1))  # (P, P, k): the stack is the fast axis
    npts = a.shape[0]
    lower = np.zeros_like(a)
    for j in range(npts):
        s = a[j:, j] - np.einsum("ipk,pk->ik", lower[j:, :j], lower[j, :j]) if j else a[j:, j].copy()
        if not np.all(s[0] > 0.0):
            raise ValueError(NOT_POSITIVE_DEFINITE)
        d = np.sqrt(s[0])
        lower[j:, j] = s / d
    return np.moveaxis(lower, -1, 0)


def correlated_unit_phasors(
    freqs_hz: np.ndarray,
    dist_unique_m: np.ndarray,
    dist_index: np.ndarray,
    phases: np.ndarray,
    mean_mps: float,
    coherence_scale_m: float,
    chunk: int | None = None,
) -> np.ndarray:
    """Veers' method: for each frequency, L(f) @ exp(i phi), with L the Cholesky factor of Coh(f).

    freqs_hz : (nf,) frequencies.
    dist_unique_m : (nd,) the distinct point-to-point distances (m); ``dist_unique_m[dist_index]`` is the
        (P, P) distance matrix, so the coherence is evaluated nd times per frequency, not P^2.
    phases : (nf, P) independent random phases (rad).
    Returns (nf, P) complex: the Fourier coefficients per unit amplitude sqrt(S df) at each point, whose
    cross-spectral matrix is Coh(f) (E[z z^H] = L L^H = Coh; see the tolerances above).
    """
    nf, npts = phases.shape
    out = np.exp(1j * phases)
    positive = dist_unique_m[dist_unique_m > 0]
    if npts < 2 or positive.size == 0:
        return out
    # The largest off-diagonal coherence sits at the smallest separation; it decides the regime.
    coh_max = iec_coherence(freqs_hz, positive.min(), mean_mps, coherence_scale_m)
    if chunk is None:
        chunk = max(1, int(4e6 // (npts * npts)))  # ~32 MB of float64 per chunk
    for exact, sel in (
        (True, coh_max >= FIRST_ORDER_TOL),
        (False, (coh_max < FIRST_ORDER_TOL) & (coh_max >= IDENTITY_TOL)),
    ):
        active = np.nonzero(sel)[0]
        for start in range(0, active.size, chunk):
            idx = active[start : start + chunk]
            coh_u = iec_coherence(freqs_hz[idx, None], dist_unique_m[None, :], mean_mps, coherence_scale_m)
            # compiled (veers_kernels): straight from the table of distinct distances, no (k, P, P) stack
            kernel = veers_kernels.cholesky_times if exact else veers_kernels.first_order
            fast = kernel(coh_u, dist_index, out[idx])
            if fast is not None:
                values, bad = fast
                if bad >= 0:
                    raise ValueError(NOT_POSITIVE_DEFINITE)
                out[idx] = values
                continue
            mats = coh_u[:, dist_index]  # (k, P, P)
            # Real matmuls on (cos, sin): L is real, and a complex matmul would first copy L to complex.
            reim = np.stack((out[idx].real, out[idx].imag), axis=-1)
            if exact:
                prod = np.matmul(batched_cholesky(mats), reim)
            else:
                prod = reim + np.matmul(np.tril(mats, -1), reim)  # (I + strict_lower(C)) z
            out[idx] = prod[..., 0] + 1j * prod[..., 1]
    return out
