"""The physics parameters of a run: one table (:class:`Physics`), the single source of their defaults, types,
ranges, units and descriptions for the code, ``--set key=value``, ``dustsph params``, the workflow schema's
``physics`` block and the generated docs (:mod:`dustsph.params`).

A snapshot stores the resolved configuration as JSON (``config`` attribute): ``setup`` (the problem and its
parameters), ``physics`` (this table) and ``run`` (times, output interval).
"""

from __future__ import annotations

from dataclasses import dataclass

from .params import Table, param, parse_setting

__all__ = ["Physics", "apply_settings", "check_physics", "default_physics"]


@dataclass(frozen=True)
class Physics(Table):
    """Physics parameters (code units: M_sun, 100 au, G = 1)."""

    eos: str = param(
        "isothermal",
        "equation of state: 'isothermal' (c_s = cs0) or 'power-law' (c_s = cs0 (R/R0)^-q)",
        choices=("isothermal", "power-law"),
    )
    cs0: float = param(1.0, "sound speed at R0", unit="code velocity", gt=0)
    q: float = param(0.0, "sound-speed power-law index, c_s ~ R^-q", ge=0)
    R0: float = param(1.0, "reference radius of the power laws", unit="code length = 100 au", gt=0)
    gravity: bool = param(False, "point-mass star gravity on/off")
    M_star: float = param(1.0, "star mass", unit="M_sun = code mass", gt=0)
    r_acc: float = param(0.004, "accretion radius; particles inside are accreted", unit="code length", ge=0)
    r_escape: float = param(
        0.0, "escape radius, 0 = none; particles beyond are removed and counted", unit="code length", ge=0
    )
    gravity_integrator: str = param(
        "kepler",
        "drift in the star's field: 'kepler' (exact orbits) or 'leapfrog' (BF05 substeps)",
        choices=("kepler", "leapfrog"),
        bf05="leapfrog",
    )
    grav_C: float = param(1.0, "gravity substep factor on sqrt(h/|f|) (BF05: 1)", gt=0)
    grav_orbit: float = param(0.05, "gravity substep cap as a fraction of 1/Omega", gt=0)
    omega_z: float = param(
        0.0,
        "vertical gravity -omega_z^2 z of a local box (settling tests), 0 = off",
        unit="1/code time",
        ge=0,
    )
    damping: float = param(
        0.0,
        "velocity damping rate for relaxing initial conditions, v *= exp(-damping dt)",
        unit="1/code time",
        ge=0,
    )
    damping_gas_only: bool = param(
        False, "apply the damping to gas particles only (a gas column held in equilibrium)"
    )
    zeta: float = param(0.1, "artificial viscosity parameter (BF05's zeta, the usual alpha)", ge=0)
    av_beta: float = param(0.0, "quadratic (beta) viscosity on approaching pairs", ge=0)
    av_switch: str = param(
        "none",
        "switch on the beta term: 'none' (beta everywhere), 'balsara' (beta f_ab, "
        "f = |div v| / (|div v| + |curl v|)) or 'reconstructed' (beta on the pair's approach left after "
        "a linear reconstruction of both velocities to the midpoint: 0 in any linear flow such as the "
        "disc's shear, full on particle noise and shocks)",
        choices=("none", "balsara", "reconstructed"),
    )
    av_noise: float = param(
        0.0,
        "linear viscosity on the pair velocity left after a linear reconstruction to the midpoint "
        "(the noise: 0 in any linear flow such as the disc's shear), on the pairs zeta acts on",
        ge=0,
    )
    av_all_pairs: bool = param(True, "linear viscosity also on receding pairs (Murray 1996 disc viscosity)")
    kernel: str = param(
        "M4",
        "SPH kernel: 'M4' cubic spline (BF05, support 2h) or 'M6' quintic (support 3h)",
        choices=("M4", "M6"),
    )
    gradh: bool = param(
        False,
        "pressure force with grad-h terms, P_i/(Omega_i rho_i^2) grad W(h_i) + (i<->j); "
        "else BF05's averaged kernel",
    )
    h_from: str = param(
        "species",
        "number density that sets h: 'all' (gas and dust together, BF05 eq. 9) or 'species' (each "
        "particle's own species: gas h from the gas, dust h from the dust; Laibe & Price 2012, Phantom)",
        choices=("all", "species"),
        bf05="all",
    )
    hfact: float = param(1.2, "h = hfact n^-1/3 (about 58 neighbours)", gt=0)
    h_tol: float = param(1e-8, "relative tolerance of the h-n Newton-Raphson", gt=0)
    courant: float = param(0.4, "dt = courant * min h / (c + 0.6 (zeta c + beta mu)) (BF05: 0.4)", gt=0)
    courant_noise: float = param(
        1.0,
        "share of the noise viscosity's signal speed a_n c in the gas's Courant limit: "
        "dt = courant h / (c + 0.6 ((zeta + courant_noise a_n) c + beta mu)); 1 counts it as zeta's",
        ge=0,
        le=1,
    )
    force_factor: float = param(0.25, "dt <= force_factor sqrt(h / |a_hydro|)", gt=0)
    dt_max: float = param(0.0, "largest step, 0 = none", unit="code time", ge=0)
    dt_orbit: float = param(0.0, "with gravity: dt <= dt_orbit / Omega(r), 0 = none (BF05: none)", ge=0)
    dt_fixed: float = param(0.0, "fixed step for tests, 0 = adaptive", unit="code time", ge=0)
    time_stepping: str = param(
        "block",
        "'block': individual steps dt_max / 2^bin per particle (Saitoh & Makino "
        "limiter); 'global': one step for all (BF05)",
        choices=("block", "global"),
        bf05="global",
    )
    box: tuple[float, float, float] = param(
        (0.0, 0.0, 0.0), "periodic box lengths per axis, 0 = open", unit="code length", ge=0
    )
    drag_scheme: str = param(
        "implicit",
        "drag integration: 'implicit' (backward Euler) or 'explicit'",
        choices=("implicit", "explicit"),
    )
    backreaction: bool = param(False, "drag of dust on gas on/off (BF05: off)")
    drag_mode: str = param(
        "physical",
        "'physical' (Epstein/Stokes per pair), 'constant-K' or 'constant-ts' (tests)",
        choices=("physical", "constant-K", "constant-ts"),
    )
    drag_K: float = param(
        1.0, "drag coefficient K for drag_mode constant-K", unit="code density / code time", gt=0
    )
    drag_ts: float = param(1.0, "stopping time for drag_mode constant-ts", unit="code time", gt=0)
    drag_kernel: str = param(
        "double-hump",
        "drag kernel: 'double-hump' (Laibe & Price 2012) or 'W' (BF05)",
        choices=("double-hump", "W"),
        bf05="W",
    )
    drag_reconstruction: str = param(
        "mc",
        "the pair drag with both velocities reconstructed to the pair's barycentre from their species' "
        "velocity gradients (Price & Laibe 2020), with van Leer's MC slope limiter ('mc'), without a limiter "
        "('unlimited': tests only), or not at all ('none'); removes the overdamping of two-fluid SPH where "
        "h > c_s t_s",
        choices=("mc", "unlimited", "none"),
        bf05="none",
    )
    drag_attach: float = param(
        0.1,
        "a grain with t_s < drag_attach x its step limit moves with its nearest gas "
        "particle plus the terminal drift t_s (a_d - a_gas), until t_s > 2 drag_attach x "
        "the limit (terminal-velocity approximation; implicit drag without "
        "backreaction only), 0 = never",
        ge=0,
        bf05=0,
    )
    drag_normalise: bool = param(
        True,
        "divide pair drag by the mean kernel sum (S_i + S_j) / 2: exact uniform-mixture rate",
        bf05=False,
    )
    drag_substeps: int = param(
        0, "drag substeps per half step, 0 = automatic from t_s (BF05 by hand: 1, 5, 25, 100)", ge=0
    )
    drag_substep_factor: float = param(1.0, "automatic substeps: dt_sub <= factor * min t_s", gt=0)
    drag_max_substeps: int = param(100, "upper limit of automatic drag substeps", ge=1)
    explicit_drag_factor: float = param(0.4, "explicit drag: dt <= factor * t_s,min", gt=0)
    sigma_H2_cm2: float = param(2.0e-15, "H2 cross-section for the mean free path", unit="cm^2", gt=0)
    grain_size_cm: float = param(0.0, "grain radius s (set by add-dust / dust set-ups)", unit="cm", ge=0)
    grain_density_gcc: float = param(1.0, "intrinsic grain density rho_int", unit="g/cm^3", gt=0)
    h_over_cs_ts_warn: float = param(
        0.1, "warn when more than this fraction of the dust under pair drag has h > c_s t_s", ge=0, le=1
    )


def default_physics() -> dict:
    """The defaults of every physics parameter, as a dict."""
    return Physics().to_dict()


def check_physics(physics: dict) -> Physics:
    """The checked :class:`Physics` of a dict of values (missing keys take their defaults); raises ValueError
    naming the key and what it allows."""
    return Physics.from_dict(physics)


def apply_settings(settings: list[str], table, target: dict, physics: dict | None = None) -> None:
    """Apply ``key=value`` strings to ``target`` (fields of the dataclass ``table``; a dict {key: value} of
    numbers stands for a table of those keys taking numbers; None for none) or, failing that (or with a
    ``physics.`` prefix), to ``physics``. Raises ValueError naming an unknown key and the allowed ones."""
    import dataclasses

    if isinstance(table, dict):
        own = list(table)
    else:
        own = [f.name for f in dataclasses.fields(table)] if table is not None else []
    phys_names = [f.name for f in dataclasses.fields(Physics)]
    for item in settings or []:
        if "=" not in item:
            raise ValueError(f"--set {item!r}: expected key=value")
        key, text = item.split("=", 1)
        key = key.strip()
        if key.startswith("physics."):
            key, where = key[len("physics.") :], "physics"
        else:
            where = "setup" if key in own else "physics"
        if where == "setup" and isinstance(table, dict):
            try:
                target[key] = float(text)
            except ValueError:
                raise ValueError(f"--set {key}={text!r}: expected a number") from None
        elif where == "setup":
            target[key] = parse_setting(table, key, text)
        elif physics is not None and key in phys_names:
            physics[key] = parse_setting(Physics, key, text)
        else:
            allowed = sorted(own) + (sorted(phys_names) if physics is not None else [])
            raise ValueError(f"unknown parameter {key!r}; allowed: {', '.join(allowed)}")
