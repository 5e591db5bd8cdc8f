"""Run configuration: the physics parameters with defaults, and parsing of ``--set key=value``.

Every parameter has a default, a type and a description with its unit. A snapshot stores the resolved
configuration as JSON (``config`` attribute): ``setup`` (the problem and its parameters), ``physics`` (below)
and ``run`` (times, output interval).
"""
from __future__ import annotations

import copy
import json
import math

# name: (default, description with unit)
PHYSICS_PARAMS: dict[str, tuple[object, str]] = {
    "eos": ("isothermal", "equation of state: 'isothermal' (c_s = cs0) or 'power-law' (c_s = cs0 (R/R0)^-q)"),
    "cs0": (1.0, "sound speed at R0 [code velocity]"),
    "q": (0.0, "sound-speed power-law index, c_s ~ R^-q [-]"),
    "R0": (1.0, "reference radius of the power laws [code length = 100 au]"),
    "gravity": (False, "point-mass star gravity on/off"),
    "M_star": (1.0, "star mass [M_sun = code mass]"),
    "r_acc": (0.004, "accretion radius [code length]; particles inside are accreted"),
    "r_escape": (0.0, "escape radius [code length], 0 = none; particles beyond are removed and counted"),
    "gravity_integrator": ("kepler", "drift in the star's field: 'kepler' (exact orbits) or 'leapfrog' (BF05 substeps)"),
    "grav_C": (1.0, "gravity substep factor on sqrt(h/|f|) (BF05: 1) [-]"),
    "grav_orbit": (0.05, "gravity substep cap as a fraction of 1/Omega [-]"),
    "omega_z": (0.0, "vertical gravity -omega_z^2 z of a local box (settling tests) [1/code time], 0 = off"),
    "damping": (0.0, "velocity damping rate for relaxing initial conditions, v *= exp(-damping dt) [1/code time]"),
    "damping_gas_only": (False, "apply the damping to gas particles only (a gas column held in equilibrium)"),
    "zeta": (0.1, "artificial viscosity parameter (BF05's zeta, the usual alpha) [-]"),
    "av_beta": (0.0, "quadratic (beta) viscosity on approaching pairs [-]"),
    "av_switch": ("none", "switch on the beta term: 'none' (beta everywhere) or 'balsara' (beta f_ab, "
                  "f = |div v| / (|div v| + |curl v|): damps noise and shocks, not the disc's shear)"),
    "av_all_pairs": (True, "linear viscosity also on receding pairs (Murray 1996 disc viscosity)"),
    "kernel": ("M4", "SPH kernel: 'M4' cubic spline (BF05, support 2h) or 'M6' quintic (support 3h)"),
    "gradh": (False, "pressure force with grad-h terms, P_i/(Omega_i rho_i^2) grad W(h_i) + (i<->j); else BF05's averaged kernel"),
    "hfact": (1.2, "h = hfact n^-1/3 (about 58 neighbours) [-]"),
    "h_tol": (1e-8, "relative tolerance of the h-n Newton-Raphson [-]"),
    "courant": (0.4, "dt = courant * min h / (c + 0.6 (zeta c + beta mu)) (BF05: 0.4) [-]"),
    "force_factor": (0.25, "dt <= force_factor sqrt(h / |a_hydro|) [-]"),
    "dt_max": (0.0, "largest step [code time], 0 = none"),
    "dt_orbit": (0.0, "with gravity: dt <= dt_orbit / Omega(r) [-], 0 = none (BF05: none)"),
    "dt_fixed": (0.0, "fixed step [code time] for tests, 0 = adaptive"),
    "time_stepping": ("block", "'block': individual steps dt_max / 2^bin per particle (Saitoh & Makino limiter); "
                      "'global': one step for all (BF05)"),
    "box": ([0.0, 0.0, 0.0], "periodic box lengths per axis [code length], 0 = open"),
    "drag_scheme": ("implicit", "drag integration: 'implicit' (backward Euler) or 'explicit'"),
    "backreaction": (False, "drag of dust on gas on/off (BF05: off)"),
    "drag_mode": ("physical", "'physical' (Epstein/Stokes per pair), 'constant-K' or 'constant-ts' (tests)"),
    "drag_K": (1.0, "drag coefficient K for drag_mode constant-K [code density / code time]"),
    "drag_ts": (1.0, "stopping time for drag_mode constant-ts [code time]"),
    "drag_kernel": ("double-hump", "drag kernel: 'double-hump' (Laibe & Price 2012) or 'W' (BF05)"),
    "drag_attach": (0.1, "a grain with t_s < drag_attach x its step limit moves with its nearest gas particle "
                    "plus the terminal drift t_s (a_d - a_gas), until t_s > 2 drag_attach x the limit "
                    "(terminal-velocity approximation; implicit drag without backreaction only), 0 = never [-]"),
    "drag_normalise": (True, "divide pair drag by the mean kernel sum (S_i + S_j) / 2: exact uniform-mixture rate"),
    "drag_substeps": (0, "drag substeps per half step, 0 = automatic from t_s (BF05 by hand: 1, 5, 25, 100)"),
    "drag_substep_factor": (1.0, "automatic substeps: dt_sub <= factor * min t_s [-]"),
    "drag_max_substeps": (100, "upper limit of automatic drag substeps [-]"),
    "explicit_drag_factor": (0.4, "explicit drag: dt <= factor * t_s,min [-]"),
    "sigma_H2_cm2": (2.0e-15, "H2 cross-section for the mean free path [cm^2]"),
    "grain_size_cm": (0.0, "grain radius s [cm] (set by add-dust / dust set-ups)"),
    "grain_density_gcc": (1.0, "intrinsic grain density rho_int [g/cm^3]"),
    "h_over_cs_ts_warn": (0.1, "warn when more than this fraction of gas particles has h > c_s t_s [-]"),
}

CHOICES = {
    "eos": ("isothermal", "power-law"),
    "drag_scheme": ("implicit", "explicit"),
    "drag_mode": ("physical", "constant-K", "constant-ts"),
    "drag_kernel": ("double-hump", "W"),
    "gravity_integrator": ("kepler", "leapfrog"),
    "kernel": ("M4", "M6"),
    "av_switch": ("none", "balsara"),
    "time_stepping": ("block", "global"),
}


def default_physics() -> dict:
    return {k: copy.deepcopy(v[0]) for k, v in PHYSICS_PARAMS.items()}


def parse_value(key: str, text: str, default):
    """Convert the text of ``--set key=text`` to the type of the parameter's default."""
    try:
        if isinstance(default, bool):
            low = text.strip().lower()
            if low in ("1", "true", "on", "yes"):
                return True
            if low in ("0", "false", "off", "no"):
                return False
            raise ValueError
        if isinstance(default, int):
            v = float(text)
            if v != int(v):
                raise ValueError
            return int(v)
        if isinstance(default, float):
            v = float(text)
            if not math.isfinite(v):
                raise ValueError
            return v
        if isinstance(default, list):
            v = json.loads(text) if text.strip().startswith("[") else [float(x) for x in text.split(",")]
            return [float(x) for x in v]
        return str(text)
    except ValueError:
        raise ValueError(f"--set {key}={text!r}: expected a value of type {type(default).__name__}") from None


def apply_settings(settings: list[str], params: dict[str, tuple[object, str]], target: dict,
                   physics: dict | None = None) -> None:
    """Apply ``key=value`` strings to ``target`` (keys of ``params``) or, failing that, to ``physics``.

    Raises ValueError naming an unknown key and the allowed ones.
    """
    for item in settings or []:
        if "=" not in item:
            raise ValueError(f"--set {item!r}: expected key=value")
        key, text = item.split("=", 1)
        key = key.strip()
        if key.startswith("physics."):
            key = key[len("physics."):]
            where = "physics"
        else:
            where = "setup" if key in params else "physics"
        if where == "setup":
            target[key] = parse_value(key, text, params[key][0])
        elif physics is not None and key in PHYSICS_PARAMS:
            physics[key] = parse_value(key, text, PHYSICS_PARAMS[key][0])
        else:
            allowed = sorted(params) + (sorted(PHYSICS_PARAMS) if physics is not None else [])
            raise ValueError(f"unknown parameter {key!r}; allowed: {', '.join(allowed)}")


def check_physics(physics: dict) -> None:
    """Validate choices and ranges; raises ValueError naming the key."""
    unknown = set(physics) - set(PHYSICS_PARAMS)
    if unknown:
        raise ValueError(f"unknown physics parameter(s) {sorted(unknown)}; allowed: {', '.join(PHYSICS_PARAMS)}")
    for k, allowed in CHOICES.items():
        if physics[k] not in allowed:
            raise ValueError(f"{k}={physics[k]!r} not allowed; choose one of {', '.join(allowed)}")
    for k in ("cs0", "hfact", "courant", "M_star", "grain_density_gcc", "h_tol", "grav_C", "grav_orbit",
              "force_factor", "sigma_H2_cm2", "drag_substep_factor", "explicit_drag_factor", "R0"):
        if not float(physics[k]) > 0:
            raise ValueError(f"{k}={physics[k]!r} must be > 0")
    for k in ("damping", "omega_z", "zeta", "drag_attach", "av_beta", "r_acc", "r_escape", "dt_max", "dt_orbit", "dt_fixed", "q", "grain_size_cm",
              "drag_substeps"):
        if float(physics[k]) < 0:
            raise ValueError(f"{k}={physics[k]!r} must be >= 0")
    if physics["drag_mode"] == "constant-K" and not physics["drag_K"] > 0:
        raise ValueError(f"drag_K={physics['drag_K']!r} must be > 0")
    if physics["drag_mode"] == "constant-ts" and not physics["drag_ts"] > 0:
        raise ValueError(f"drag_ts={physics['drag_ts']!r} must be > 0")
    if len(physics["box"]) != 3 or any(b < 0 for b in physics["box"]):
        raise ValueError(f"box={physics['box']!r} must be three lengths >= 0")
