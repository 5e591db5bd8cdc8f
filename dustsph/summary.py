"""Run summary: is a run trustworthy? One row per grain size, for the run log and the workflow report.

For each run (the snapshots of one grain size) :func:`run_summary` measures, at its latest snapshot:

- the Stokes number range at the dust particles, St = Omega_K t_s with the Epstein stopping time
  t_s = s rho_int / (rho_gas c_s) (BF05 eq. 19), rho_gas interpolated with the SPH kernel at each dust
  particle (the gather sum of :mod:`dustsph.density`, with the snapshot's h), Omega_K and c_s at its
  cylindrical radius; also the fraction of dust particles whose mean free path puts them in the Stokes regime
  (s > 9 lambda / 4, lambda = m_H2 / (sigma_H2 rho_gas)), where the Epstein St is only indicative;
- the radius where mu = 1/(Omega t_s) = 1 in the midplane (BF05 eq. 21, Fig. 3), from the azimuthally averaged
  midplane gas density (:func:`dustsph.analysis.interpolate.azimuthal_average`); mu > 1 is drag-dominated;
- the mass accreted by the star and the particles that escaped (counts and masses, gas and dust), and the
  mass balance |particles + accreted + escaped - initial| / initial;
- the resolution: h/H for the gas particles, H = c_s / Omega_K, as the median per radial bin (8 log bins, as
  the run log's resolution line); where the median exceeds 1 the disc's vertical structure is unresolved
  (BF05 section 3.5);
- the equivalent Shakura-Sunyaev viscosity alpha_SS ~ zeta <h> / (10 H) (PHYSICS.md section 2) per radial bin
  (the zeta term only: the beta term needs the switch values of the run, which its run log reports);
- the fraction of dust particles with h > c_s t_s, where two-fluid SPH overdamps the drag (Laibe & Price
  2012), among the grains the pair drag acts on (those carried by gas particles, dustsph.attach, take none);
  with the velocity reconstruction, the fraction of their drag pairs that it leaves uncorrected (its limiter
  drops slopes of opposite sign), the only pairs that still overdamp.

Flags (warnings that make a run untrustworthy at a glance) use the thresholds below. :func:`format_summary`
renders the dictionary as a fixed-width table with the flags under it.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from . import __version__, diagnostics, units
from .atomic import atomic_write_text
from .config import Physics
from .diagnostics import sph_densities
from .particles import DUST, GAS

__all__ = ["THRESHOLDS", "format_summary", "register", "run_summary", "sph_densities"]

#: limits above which a run is flagged (fractions unless said otherwise)
THRESHOLDS = {
    "unresolved_gas_fraction": 0.10,  # gas particles with h > H
    "overdamped_dust_fraction": Physics().h_over_cs_ts_warn,  # dust with h > c_s t_s
    "escaped_dust_fraction": 0.05,  # dust mass removed beyond r_escape
    "alpha_ss_max": 0.05,  # artificial viscosity as strong as a very turbulent disc
    "mass_balance": 1e-8,  # relative mass-conservation error
    "stokes_regime_fraction": 0.0,  # dust particles outside the Epstein regime
}
N_BINS = 8


# ------------------------------------------------------------------------------------------------------------
# shared helpers
# ------------------------------------------------------------------------------------------------------------
def _physics(snap) -> Physics:
    return Physics.from_dict(snap.config.get("physics") or {})


def _peek(path: Path):
    """(time, grain_size_cm or None) of a snapshot without loading its arrays; ValueError if not a
    snapshot."""
    import h5py

    from .io import SCHEMA

    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("schema") != SCHEMA:
                raise ValueError(f"{path}: not a dustsph snapshot")
            g = float(f["dust"].attrs["grain_size_cm"]) if "dust" in f else None
            return float(f.attrs["time"]), g
    except OSError:
        raise ValueError(f"{path}: not a dustsph snapshot (not an HDF5 file)") from None


def _f(x):
    """JSON-friendly float (None for NaN/inf)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


# ------------------------------------------------------------------------------------------------------------
# the measurements
# ------------------------------------------------------------------------------------------------------------
def _disc_geometry(snap, phys):
    """Cylindrical R, Omega_K and c_s at every particle (code units); None if not a disc around a star."""
    return diagnostics.disc_geometry(snap.particles.pos, phys)


def _stokes(snap, phys, geom, rho_g, partners):
    p = snap.particles
    dust = p.species == DUST
    out = {
        "min": None,
        "median": None,
        "max": None,
        "n_without_gas": 0,
        "stokes_regime_fraction": None,
        "overdamped_fraction": None,
        "overdamped_counts": None,
    }
    if not np.any(dust) or snap.grain_size_cm is None:
        return out
    s = units.cm_to_code(snap.grain_size_cm)
    rho_int = units.gcc_to_code(snap.grain_density_gcc)
    _, omega, cs = geom if geom is not None else (None, None, None)
    cs_d = cs[dust] if cs is not None else np.full(dust.sum(), float(phys.cs0))
    rg = rho_g[dust]
    ok = rg > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        ts = np.where(ok, s * rho_int / (np.where(ok, rg, 1.0) * cs_d), np.inf)  # Epstein, BF05 eq. 19
    out["n_without_gas"] = int(np.count_nonzero(partners[dust] == 0))
    if geom is not None:
        st = omega[dust] * ts
        if np.any(ok):
            out["min"], out["median"], out["max"] = (_f(v) for v in np.percentile(st[ok], [0, 50, 100]))
    if np.any(ok):
        out["stokes_regime_fraction"] = _f(np.mean(diagnostics.stokes_regime(s, rg[ok], phys.sigma_H2_cm2)))
        # grains carried by a gas particle (t_s << dt; restart data carrier_id >= 0) take no pair drag
        extra = snap.extra or {}
        cid = extra.get("carrier_id")
        paired = ok if cid is None or len(cid) != p.n else ok & (np.asarray(cid)[dust] < 0)
        over = diagnostics.overdamped(p.h[dust][paired], cs_d[paired], ts[paired])
        # with the velocity reconstruction (restart data drag_uncovered: the fraction of each particle's drag
        # pairs its limiter leaves uncorrected) only those pairs overdamp: the fraction counts them
        unc = extra.get("drag_uncovered")
        if unc is not None and len(unc) == p.n:
            out["overdamped_counts"] = "drag pairs the velocity reconstruction does not correct"
            over = over * np.asarray(unc)[dust][paired]
        else:
            out["overdamped_counts"] = "dust under pair drag"
        out["overdamped_fraction"] = _f(np.mean(over) if np.any(paired) else 0.0)
    return out


def _mu_one_radius(snap, phys, geom):
    """Radii [au] where the midplane mu crosses 1, and where mu > 1 ('inside', 'outside', ...)."""
    from .analysis import theory
    from .analysis.interpolate import azimuthal_average
    from .eos import sound_speed

    p = snap.particles
    gas = p.species == GAS
    if geom is None or snap.grain_size_cm is None or not np.any(gas):
        return None, None, None
    Rg = np.hypot(p.pos[gas, 0], p.pos[gas, 1])
    rmin = max(float(np.percentile(Rg, 1)), 1e-6)
    rmax = float(np.percentile(Rg, 99))
    if not rmax > rmin:
        return None, None, None
    Rgrid = np.geomspace(rmin, rmax, 64)
    rho_mid = azimuthal_average(p.pos[gas], p.h[gas], p.mass[gas], Rgrid, np.zeros(1))[:, 0]
    pts = np.zeros((len(Rgrid), 3))
    pts[:, 0] = Rgrid
    cs = sound_speed(pts, phys.to_dict())
    omega = np.sqrt(float(phys.M_star) / Rgrid**3)
    s = units.cm_to_code(snap.grain_size_cm)
    rho_int = units.gcc_to_code(snap.grain_density_gcc)
    mu = theory.mu_parameter(rho_mid, cs, omega, s, rho_int)
    good = mu > 0
    if not np.any(good):
        return [], "nowhere", None
    lr, lm = np.log(Rgrid[good]), np.log(mu[good])
    cross = []
    for i in range(len(lm) - 1):
        if (lm[i] > 0) != (lm[i + 1] > 0):
            t = lm[i] / (lm[i] - lm[i + 1])
            cross.append(_f(units.code_to_au(math.exp(lr[i] + t * (lr[i + 1] - lr[i])))))
    if not cross:
        where = "everywhere" if lm[0] > 0 else "nowhere"
    elif len(cross) == 1:
        where = "inside" if lm[0] > 0 else "outside"
    else:
        where = "several bands"
    mu_range = [_f(mu[good].min()), _f(mu[good].max())]
    return cross, where, mu_range


def _resolution(snap, phys, geom):
    p = snap.particles
    gas = p.species == GAS
    res = {
        "unresolved_fraction": None,
        "unresolved_R_au": None,
        "h_over_H_unresolved_median": None,
        "h_over_H_max_bin": None,
        "alpha_ss_min": None,
        "alpha_ss_max": None,
        "alpha_ss_at_R0": None,
        "bins": [],
    }
    if geom is None or np.count_nonzero(gas) < 10:
        return res
    R, omega, cs = (a[gas] for a in geom)
    ratio = p.h[gas] / (cs / omega)
    unres_edges = []
    alphas = []
    R0 = float(phys.R0)
    best = None
    for a, b, sel in diagnostics.radial_bins(R, N_BINS):
        hh = float(np.median(ratio[sel]))
        alpha = diagnostics.alpha_ss(float(phys.zeta), hh)
        res["bins"].append(
            {
                "R_au": [_f(units.code_to_au(a)), _f(units.code_to_au(b))],
                "h_over_H": _f(hh),
                "alpha_ss": _f(alpha),
                "n_gas": int(sel.sum()),
            }
        )
        alphas.append(alpha)
        if hh > 1:
            unres_edges.append((a, b))
        if a <= R0 < b:
            best = alpha
    un = ratio > 1
    res["unresolved_fraction"] = _f(np.mean(un))
    if np.any(un):
        res["h_over_H_unresolved_median"] = _f(np.median(ratio[un]))
    if unres_edges:
        res["unresolved_R_au"] = [
            _f(units.code_to_au(unres_edges[0][0])),
            _f(units.code_to_au(unres_edges[-1][1])),
        ]
    if res["bins"]:
        res["h_over_H_max_bin"] = max(b["h_over_H"] for b in res["bins"])
        res["alpha_ss_min"], res["alpha_ss_max"] = _f(min(alphas)), _f(max(alphas))
    res["alpha_ss_at_R0"] = _f(best)
    return res


def _summarise_run(paths_times, group_key):
    """Summary dict for the snapshots of one run (list of (path, time), sorted by time)."""
    from .io import read_snapshot

    last_path = paths_times[-1][0]
    snap = read_snapshot(last_path, restart=True)  # the restart data say which grains gas particles carry
    phys = _physics(snap)
    geom = _disc_geometry(snap, phys)
    p = snap.particles
    rho_g, _, partners = sph_densities(snap, with_partners=True)
    m = snap.species_mass()
    init = snap.initial_mass
    total0 = float(init.sum())
    balance = (
        abs(float((m + snap.accreted_mass + snap.escaped_mass - init).sum())) / total0 if total0 > 0 else 0.0
    )
    t_inj = snap.t_inject
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(init > 0, snap.accreted_mass / np.where(init > 0, init, 1.0), 0.0)
        efrac = np.where(init > 0, snap.escaped_mass / np.where(init > 0, init, 1.0), 0.0)
    mu_cross, mu_where, mu_range = _mu_one_radius(snap, phys, geom)
    out = {
        "grain_label": units.format_length_cm(snap.grain_size_cm) if snap.grain_size_cm else "gas only",
        "grain_size_cm": _f(snap.grain_size_cm),
        "grain_density_gcc": _f(snap.grain_density_gcc),
        "snapshot": str(last_path),
        "n_snapshots": len(paths_times),
        "time_yr": _f(units.code_to_yr(snap.time)),
        "time_since_injection_yr": _f(units.code_to_yr(snap.time - t_inj)) if t_inj is not None else None,
        "n_gas": p.count(GAS),
        "n_dust": p.count(DUST),
        "zeta": _f(phys.zeta),
        "stokes": _stokes(snap, phys, geom, rho_g, partners),
        "mu1_radius_au": mu_cross,
        "mu_gt_1": mu_where,
        "mu_midplane_range": mu_range,
        "accreted": {
            "mass_gas_msun": _f(snap.accreted_mass[GAS]),
            "mass_dust_msun": _f(snap.accreted_mass[DUST]),
            "fraction_gas": _f(frac[GAS]),
            "fraction_dust": _f(frac[DUST]),
            "count_gas": int(snap.accreted_count[GAS]),
            "count_dust": int(snap.accreted_count[DUST]),
        },
        "escaped": {
            "mass_gas_msun": _f(snap.escaped_mass[GAS]),
            "mass_dust_msun": _f(snap.escaped_mass[DUST]),
            "fraction_gas": _f(efrac[GAS]),
            "fraction_dust": _f(efrac[DUST]),
            "count_gas": int(snap.escaped_count[GAS]),
            "count_dust": int(snap.escaped_count[DUST]),
        },
        "mass_balance": _f(balance),
        "resolution": _resolution(snap, phys, geom),
    }
    out["flags"] = _flags(out, phys)
    out["trustworthy"] = not out["flags"]
    return out


def _pct(x):
    return f"{100 * x:.3g} %"


def _flags(s, phys):
    flags = []
    th = dict(THRESHOLDS)
    th["overdamped_dust_fraction"] = float(phys.h_over_cs_ts_warn)
    r = s["resolution"]
    if r["unresolved_fraction"] is not None and r["unresolved_fraction"] > th["unresolved_gas_fraction"]:
        where = (
            f" at R = {r['unresolved_R_au'][0]:.3g}-{r['unresolved_R_au'][1]:.3g} au"
            if r["unresolved_R_au"]
            else ""
        )
        flags.append(
            f"unresolved: h > H for {_pct(r['unresolved_fraction'])} of the gas{where} "
            f"(median h/H {r['h_over_H_unresolved_median']:.2g}; BF05 section 3.5)"
        )
    st = s["stokes"]
    if st["overdamped_fraction"] is not None and st["overdamped_fraction"] > th["overdamped_dust_fraction"]:
        flags.append(
            f"overdamped: h > c_s t_s for {_pct(st['overdamped_fraction'])} of the "
            f"{st['overdamped_counts'] or 'dust'} (two-fluid SPH overdamps there, Laibe & Price 2012)"
        )
    if (
        st["stokes_regime_fraction"] is not None
        and st["stokes_regime_fraction"] > th["stokes_regime_fraction"]
    ):
        flags.append(
            f"drag regime: {_pct(st['stokes_regime_fraction'])} of the dust is in the Stokes regime "
            "(s > 9 lambda / 4): the Epstein Stokes numbers above are indicative only"
        )
    if st["n_without_gas"]:
        flags.append(
            f"{st['n_without_gas']} dust particle(s) have no gas within their kernel or any gas kernel "
            "(no drag)"
        )
    esc = s["escaped"]["fraction_dust"]
    if esc is not None and esc > th["escaped_dust_fraction"]:
        flags.append(f"escaped: {_pct(esc)} of the dust mass left the domain")
    if r["alpha_ss_max"] is not None and r["alpha_ss_max"] > th["alpha_ss_max"]:
        flags.append(
            f"viscous: alpha_SS up to {r['alpha_ss_max']:.2g} (> {th['alpha_ss_max']:g}); "
            "artificial viscosity drives the gas evolution"
        )
    if s["mass_balance"] is not None and s["mass_balance"] > th["mass_balance"]:
        flags.append(f"mass balance off by {s['mass_balance']:.2g} (relative)")
    return flags


# ------------------------------------------------------------------------------------------------------------
# public API
# ------------------------------------------------------------------------------------------------------------
def run_summary(snapshot_paths) -> dict:
    """Summarise runs for the run log and the report: one entry per grain size (see the module docstring).

    Parameters
    ----------
    snapshot_paths : a path or a list of snapshot files and/or run directories (all ``snap_NNNNN.h5`` inside),
        of one or several runs. Snapshots are grouped by grain size (gas-only snapshots form their own group);
        each group is measured at its latest snapshot. ``*.json`` paths are earlier summaries (the JSON form):
        their runs are taken as they are, so runs summarised one at a time merge into one table.

    Returns
    -------
    dict (JSON-serialisable) with ``dustsph_version``, ``thresholds``, ``runs`` (a list sorted by grain size,
    gas only first; each with ``grain_label``, ``stokes`` {min, median, max, ...}, ``mu1_radius_au``,
    ``accreted``, ``escaped``, ``resolution`` {unresolved_fraction, unresolved_R_au, alpha_ss_min/max/at_R0,
    bins}, ``flags`` and ``trustworthy``) and ``trustworthy`` (all runs).

    Raises
    ------
    ValueError
        No snapshots, a file that is not a dustsph snapshot or summary, or two summaries of one grain size.
    """
    from .analysis.reduce import expand_snapshot_paths

    if isinstance(snapshot_paths, (str, Path)):
        snapshot_paths = [snapshot_paths]
    earlier = [Path(p) for p in snapshot_paths if str(p).endswith(".json")]
    snaps = [p for p in snapshot_paths if not str(p).endswith(".json")]
    files = list(dict.fromkeys(expand_snapshot_paths(snaps))) if snaps else []
    groups: dict = {}
    for f in files:
        t, g = _peek(f)
        groups.setdefault(g, []).append((f, t))
    runs = [
        (key, "snapshots", _summarise_run(sorted(pts, key=lambda ft: ft[1]), key))
        for key, pts in groups.items()
    ]
    for path in earlier:
        for run in _earlier_runs(path):
            runs.append((run.get("grain_size_cm"), str(path), run))
    seen: dict = {}
    for key, source, _ in runs:
        if key in seen:
            label = "gas only" if key is None else units.format_length_cm(key)
            raise ValueError(f"two summaries of the {label} run: {seen[key]} and {source}")
        seen[key] = source
    runs = [r for _, _, r in sorted(runs, key=lambda r: -1.0 if r[0] is None else r[0])]
    return {
        "dustsph_version": __version__,
        "thresholds": dict(THRESHOLDS),
        "runs": runs,
        "trustworthy": all(r["trustworthy"] for r in runs),
    }


def _earlier_runs(path: Path) -> list:
    """The runs of an earlier summary's JSON form (``--json-output``), e.g. one written per grain size."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise ValueError(f"{path}: not a readable dustsph summary JSON ({e})") from None
    runs = data.get("runs") if isinstance(data, dict) else None
    if not isinstance(runs, list) or not all(isinstance(r, dict) and "grain_label" in r for r in runs):
        raise ValueError(f"{path}: not a dustsph summary (no list of runs with grain_label)")
    return runs


def _g(x, fmt="{:.2g}"):
    return "-" if x is None else fmt.format(x)


def format_summary(summary: dict) -> str:
    """The summary as a fixed-width table (one row per grain size) followed by the flags of each run."""
    head = [
        "size",
        "t-t_inj[yr]",
        "St min/median/max",
        "R(mu=1)[au]",
        "accreted dust",
        "escaped g/d",
        "h>H (gas)",
        "alpha_SS",
        "verdict",
    ]
    rows = []
    for r in summary.get("runs", []):
        st = r["stokes"]
        stokes = "-" if st["min"] is None else f"{st['min']:.2g}/{st['median']:.2g}/{st['max']:.2g}"
        if r["mu1_radius_au"]:
            mu = ",".join(f"{x:.3g}" for x in r["mu1_radius_au"]) + (
                f" (>1 {r['mu_gt_1']})" if r["mu_gt_1"] in ("inside", "outside") else ""
            )
        else:
            mu = {"everywhere": "mu>1 all R", "nowhere": "mu<1 all R"}.get(r["mu_gt_1"], "-")
        acc = r["accreted"]
        accs = (
            "-"
            if not r["n_dust"] and not acc["count_dust"]
            else (f"{acc['mass_dust_msun']:.2g} Msun ({_pct(acc['fraction_dust'] or 0.0)})")
        )
        esc = r["escaped"]
        escs = f"{esc['count_gas']}/{esc['count_dust']}"
        res = r["resolution"]
        if res["unresolved_fraction"] is None:
            hh = "-"
        elif res["unresolved_R_au"]:
            hh = (
                f"{_pct(res['unresolved_fraction'])} {res['unresolved_R_au'][0]:.3g}-"
                f"{res['unresolved_R_au'][1]:.3g}au h/H {res['h_over_H_unresolved_median']:.2g}"
            )
        elif res["unresolved_fraction"] > 0:
            hh = f"{_pct(res['unresolved_fraction'])} h/H {res['h_over_H_unresolved_median']:.2g}"
        else:
            hh = "resolved"
        alpha = "-" if res["alpha_ss_min"] is None else f"{res['alpha_ss_min']:.2g}-{res['alpha_ss_max']:.2g}"
        verdict = "OK" if r["trustworthy"] else f"CHECK ({len(r['flags'])})"
        rows.append(
            [
                r["grain_label"],
                _g(r["time_since_injection_yr"], "{:.4g}"),
                stokes,
                mu,
                accs,
                escs,
                hh,
                alpha,
                verdict,
            ]
        )
    widths = [max(len(str(x)) for x in col) for col in zip(head, *rows)]

    def line(cells):
        return "  ".join(str(c).ljust(w) for c, w in zip(cells, widths)).rstrip()

    out = [
        f"dustsph run summary (dustsph {summary.get('dustsph_version', '?')}): "
        + (
            "all runs pass the checks"
            if summary.get("trustworthy")
            else "some runs need a look (flags below)"
        ),
        line(head),
        line(["-" * w for w in widths]),
    ]
    out += [line(r) for r in rows]
    flagged = [r for r in summary.get("runs", []) if r["flags"]]
    if flagged:
        out.append("flags:")
        for r in flagged:
            for fl in r["flags"]:
                out.append(f"  {r['grain_label']}: {fl}")
    out.append(
        "St = Omega t_s (Epstein) at the dust particles; R(mu=1): midplane; h>H: gas particles with "
        "h > c_s/Omega (fraction, radii, median h/H); alpha_SS ~ zeta <h>/(10 H) over radius."
    )
    return "\n".join(out)


def _cmd_summary(args):
    s = run_summary(args.paths)
    text = json.dumps(s, indent=2) if args.json else format_summary(s)
    if args.output:
        atomic_write_text(args.output, text + "\n")
    else:
        print(text)
    if args.json_output:
        atomic_write_text(args.json_output, json.dumps(s, indent=2) + "\n")


def register(subparsers) -> None:
    """Add ``dustsph summary PATH... [--json] [-o FILE] [--json-output FILE]`` (once: a second call does
    nothing)."""
    if "summary" in subparsers.choices:
        return
    s = subparsers.add_parser("summary", help="trust-at-a-glance summary of runs (one row per grain size)")
    s.add_argument(
        "paths",
        nargs="+",
        help="snapshot files and/or run directories, or earlier summaries (*.json) to merge",
    )
    s.add_argument("--json", action="store_true", help="print the summary as JSON")
    s.add_argument("-o", "--output", help="write to this file instead of the terminal")
    s.add_argument("--json-output", metavar="FILE", help="also write the JSON form to FILE (for reports)")
    s.set_defaults(func=_cmd_summary)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m dustsph.summary", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command")
    register(sub)
    args = ap.parse_args(["summary", *(sys.argv[1:] if argv is None else argv)])
    try:
        args.func(args)
    except ValueError as e:
        print(f"dustsph: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
