"""The fields of a reduction, one row each: dimensions, CF units and long name (the netCDF file's table of
contents; :mod:`dustsph.analysis.reduce` fills them, docs/formats.md lists them)."""

from __future__ import annotations

_G = "g cm-3"
_V = "cm s-1"
VARIABLES = {
    # name: (dims, units, long_name)
    "rho_gas": (("time", "R", "z"), _G, "azimuthally averaged gas density"),
    "rho_dust": (("time", "R", "z"), _G, "azimuthally averaged dust density"),
    "epsilon": (("time", "R", "z"), "1", "volume dust-to-gas ratio rho_dust/rho_gas (NaN where rho_gas = 0)"),
    "vR_gas": (("time", "R", "z"), _V, "mass-weighted azimuthal mean radial velocity of the gas"),
    "vz_gas": (("time", "R", "z"), _V, "mass-weighted azimuthal mean vertical velocity of the gas"),
    "vphi_gas": (("time", "R", "z"), _V, "mass-weighted azimuthal mean azimuthal velocity of the gas"),
    "vR_dust": (("time", "R", "z"), _V, "mass-weighted azimuthal mean radial velocity of the dust"),
    "vz_dust": (("time", "R", "z"), _V, "mass-weighted azimuthal mean vertical velocity of the dust"),
    "vphi_dust": (("time", "R", "z"), _V, "mass-weighted azimuthal mean azimuthal velocity of the dust"),
    "mu": (("time", "R", "z"), "1", "mu = 1/(Omega t_s), orbital over stopping time (BF05 eq. 21)"),
    "vz_garaud": (
        ("time", "R", "z"),
        _V,
        "Garaud et al. 2004 settling velocity -z/mu = -Omega^2 t_s z (BF05 eq. 22)",
    ),
    "rho_gas_faceon": (("time", "x", "y"), _G, "gas density in the midplane slice z = 0"),
    "rho_dust_faceon": (("time", "x", "y"), _G, "dust density in the midplane slice z = 0"),
    "rho_gas_edgeon": (("time", "x", "z_edge"), _G, "gas density in the edge-on slice y = 0"),
    "rho_dust_edgeon": (("time", "x", "z_edge"), _G, "dust density in the edge-on slice y = 0"),
    "sigma_gas": (("time", "R"), "g cm-2", "azimuthally averaged gas surface density"),
    "sigma_dust": (("time", "R"), "g cm-2", "azimuthally averaged dust surface density"),
    "sigma_ratio": (("time", "R"), "1", "surface-density dust-to-gas ratio Sigma_dust/Sigma_gas"),
    "rho_gas_mid": (("time", "R"), _G, "azimuthally averaged midplane gas density"),
    "rho_dust_mid": (("time", "R"), _G, "azimuthally averaged midplane dust density"),
    "epsilon_mid": (("time", "R"), "1", "midplane volume dust-to-gas ratio"),
    "H_gas": (
        ("time", "R"),
        "au",
        "rms height of the interpolated gas density, sqrt(int rho z^2 dz / Sigma)",
    ),
    "H_dust": (("time", "R"), "au", "dust scale height: rms height of the interpolated dust density"),
    "vR_gas_mean": (("time", "R"), _V, "column mass-weighted mean radial velocity of the gas"),
    "vR_dust_mean": (("time", "R"), _V, "column mass-weighted mean radial velocity of the dust"),
    "vphi_gas_mid": (("time", "R"), _V, "mass-weighted azimuthal mean gas v_phi in the midplane"),
    "stokes_mid": (("time", "R"), "1", "midplane Stokes number Omega t_s = 1/mu(z = 0)"),
    "vR_dust_TL": (
        ("time", "R"),
        _V,
        "Takeuchi & Lin 2002 dust drift velocity at the midplane (measured gas v_R, St = stokes_mid)",
    ),
    "rho_gas_vprof": (("time", "z_vprof"), _G, "azimuthally averaged gas density at R = profile_radius_au"),
    "rho_dust_vprof": (("time", "z_vprof"), _G, "azimuthally averaged dust density at R = profile_radius_au"),
    "vz_dust_vprof": (("time", "z_vprof"), _V, "mass-weighted mean dust v_z at R = profile_radius_au"),
    "vz_garaud_vprof": (("time", "z_vprof"), _V, "Garaud v_z = -z/mu at R = profile_radius_au"),
    "mass_gas": (("time",), "Msun", "gas mass on particles"),
    "mass_dust": (("time",), "Msun", "dust mass on particles"),
    "accreted_mass_gas": (("time",), "Msun", "gas mass accreted by the star"),
    "accreted_mass_dust": (("time",), "Msun", "dust mass accreted by the star"),
    "escaped_mass_gas": (("time",), "Msun", "gas mass removed beyond the outer boundary"),
    "escaped_mass_dust": (("time",), "Msun", "dust mass removed beyond the outer boundary"),
    "grid_mass_ratio_gas": (
        ("time",),
        "1",
        "int 2 pi R Sigma_gas dR on the R grid / gas particle mass in R range",
    ),
    "grid_mass_ratio_dust": (
        ("time",),
        "1",
        "int 2 pi R Sigma_dust dR on the R grid / dust particle mass in R range",
    ),
    "n_gas": (("time",), "1", "number of gas particles"),
    "n_dust": (("time",), "1", "number of dust particles"),
}
THEORY_VARIABLES = {
    "Omega": (("R",), "s-1", "Keplerian angular frequency at the midplane"),
    "v_K": (("R",), _V, "Keplerian velocity at the midplane"),
    "cs_mid": (("R",), _V, "sound speed of the equation of state"),
    "H_over_R": (("R",), "1", "aspect ratio c_s/v_K"),
    "eta_TL": (("R",), "1", "Takeuchi & Lin 2002 eta at the midplane, -(H/R)^2 (p + q)"),
    "vphi_gas_TL": (("R",), _V, "pressure-supported gas rotation (Takeuchi & Lin 2002 eq. 7, midplane)"),
}
COORDS = {
    "time": ("yr", "time since the start of the simulation"),
    "time_since_injection_yr": ("yr", "time since dust injection"),
    "R": ("au", "cylindrical radius"),
    "z": ("au", "height above the midplane"),
    "z_edge": ("au", "height above the midplane (edge-on slice)"),
    "x": ("au", "x (face-on and edge-on slices)"),
    "y": ("au", "y (face-on slice)"),
    "z_vprof": ("au", "height above the midplane for the vertical profiles at R = profile_radius_au"),
}
_DUST_VARS = (
    "rho_dust",
    "epsilon",
    "vR_dust",
    "vz_dust",
    "vphi_dust",
    "rho_dust_faceon",
    "rho_dust_edgeon",
    "sigma_dust",
    "sigma_ratio",
    "rho_dust_mid",
    "epsilon_mid",
    "H_dust",
    "vR_dust_mean",
    "rho_dust_vprof",
    "vz_dust_vprof",
)
