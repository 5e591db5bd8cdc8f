"""Theory curves the figures compare with (code units, G = 1, unless a name says otherwise).

References
----------
- Barriere-Fouchet et al. 2005 (BF05), A&A 443, 185: Epstein stopping time (19), mu (21), Garaud v_z (22).
- Garaud, Barriere-Fouchet & Lin 2004, ApJ 603, 292: strong-drag terminal velocity v_z = -Omega^2 t_s z.
- Takeuchi & Lin 2002, ApJ 581, 1344 (TL02): gas rotation (their eq. 7) and the test-particle radial drift
  velocity v_r,d = (v_r,g / St - eta v_K) / (St + 1/St) (their eq. 23), with
  eta = -(h/r)^2 (p + q + (q+3)/2 z^2/h^2) in THEIR exponents: rho_g ∝ r^p at the midplane, T ∝ r^q.
  The factor two: Nakagawa, Sekiya & Hayashi 1986 write v_phi,g = (1 - eta_NSH) v_K and
  v_r,d = -2 eta_NSH v_K St / (1 + St^2); TL02's midplane gas rotation is v_K (1 - eta_TL / 2), so
  eta_TL = 2 eta_NSH. We use TL02's eta throughout (PHYSICS.md section 7).

For the dustsph disc (Sigma ∝ R^-p_sigma, c_s ∝ R^-q_cs, PHYSICS.md section 1) the TL02 exponents are
p_TL = -(p_sigma + 3/2 - q_cs) and q_TL = -2 q_cs (:func:`tl_exponents`): by default p_TL = -2.625 and
q_TL = -0.75.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "drift_velocity_takeuchi_lin",
    "eta_takeuchi_lin",
    "garaud_vz",
    "gas_rotation_velocity",
    "keplerian_omega",
    "keplerian_velocity",
    "mu_parameter",
    "stopping_time_epstein",
    "tl_exponents",
]


def keplerian_omega(R, M_star: float = 1.0):
    """Omega_K = sqrt(G M / R^3) (code units, G = 1)."""
    R = np.asarray(R, dtype=np.float64)
    with np.errstate(divide="ignore"):
        return np.sqrt(M_star / R**3)


def keplerian_velocity(R, M_star: float = 1.0):
    """v_K = sqrt(G M / R) (code units)."""
    R = np.asarray(R, dtype=np.float64)
    with np.errstate(divide="ignore"):
        return np.sqrt(M_star / R)


def stopping_time_epstein(rho_gas, cs, s, rho_int):
    """Epstein stopping time t_s = s rho_int / (c_s rho_gas) (BF05 eq. 19); +inf where rho_gas = 0.

    All arguments in code units (s: grain radius, rho_int: intrinsic grain density).
    """
    rho_gas = np.asarray(rho_gas, dtype=np.float64)
    with np.errstate(divide="ignore"):
        return s * rho_int / (np.asarray(cs, dtype=np.float64) * rho_gas)


def mu_parameter(rho_gas, cs, omega, s, rho_int):
    """mu = (1/Omega)(rho_gas/rho_int)(c_s/s) = 1/(Omega t_s) (BF05 eq. 21); 1/mu is the Stokes number."""
    return np.asarray(rho_gas, dtype=np.float64) * cs / (np.asarray(omega, dtype=np.float64) * s * rho_int)


def garaud_vz(z, omega, mu):
    """Garaud et al. (2004) strong-drag settling velocity v_z = -Omega z / mu = -Omega^2 t_s z (BF05 eq. 22,
    there with Omega = 1). NaN where mu = 0 (no gas: no terminal velocity)."""
    mu = np.asarray(mu, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        v = -np.asarray(omega, dtype=np.float64) * np.asarray(z, dtype=np.float64) / mu
    return np.where(mu > 0, v, np.nan)


def tl_exponents(p_sigma: float, q_cs: float):
    """TL02 exponents (p_TL: midplane rho_g ∝ R^p_TL, q_TL: T ∝ R^q_TL) for Sigma ∝ R^-p_sigma, c_s ∝ R^-q_cs.

    H = c_s / Omega ∝ R^(3/2 - q_cs), so rho_mid = Sigma / (sqrt(2 pi) H) ∝ R^-(p_sigma + 3/2 - q_cs).
    """
    return -(p_sigma + 1.5 - q_cs), -2.0 * q_cs


def eta_takeuchi_lin(h_over_r, p_tl: float, q_tl: float, z_over_h=0.0):
    """TL02's eta = -(h/r)^2 (p + q + (q + 3)/2 z^2/h^2) (exponents in TL02's convention, see module doc)."""
    h_over_r = np.asarray(h_over_r, dtype=np.float64)
    zeta2 = np.asarray(z_over_h, dtype=np.float64) ** 2
    return -(h_over_r**2) * (p_tl + q_tl + 0.5 * (q_tl + 3.0) * zeta2)


def drift_velocity_takeuchi_lin(stokes, eta, v_k, v_r_gas=0.0):
    """Test-particle radial drift velocity (TL02 eq. 23; Nakagawa et al. 1986):

    v_r,d = (v_r,g / St - eta v_K) / (St + 1/St) = (v_r,g - eta v_K St) / (1 + St^2),

    written in the second form so St -> 0 gives v_r,g and St -> inf gives 0. St = Omega t_s = 1/mu.
    Units: those of v_k and v_r_gas.
    """
    st = np.asarray(stokes, dtype=np.float64)
    return (np.asarray(v_r_gas, dtype=np.float64) - np.asarray(eta) * np.asarray(v_k) * st) / (1.0 + st * st)


def gas_rotation_velocity(v_k, h_over_r, p_tl: float, q_tl: float, z_over_h=0.0):
    """Pressure-supported gas rotation v_phi,g = v_K sqrt(1 + (h/r)^2 (p + q + (q/2) z^2/h^2)) (TL02 eq. 7,
    squared form; v_K the midplane Keplerian speed): radial hydrostatic balance of an isothermal column."""
    h_over_r = np.asarray(h_over_r, dtype=np.float64)
    zeta2 = np.asarray(z_over_h, dtype=np.float64) ** 2
    return np.asarray(v_k) * np.sqrt(1.0 + h_over_r**2 * (p_tl + q_tl + 0.5 * q_tl * zeta2))
