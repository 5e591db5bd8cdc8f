# Helpers shared by all rules: config validation, every output path, the command lines' fixed parts.
# No physics here: the rules call the `dustsph` command line, which does all the work.

import hashlib
import json
import math
import os
import sys
from pathlib import Path

from snakemake.exceptions import WorkflowError
from snakemake.utils import validate


# ------------------------------------------------------------------------------------------------ config
def _format_path(path):
    """'dust.sizes[0]' from a jsonschema error path."""
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "(top level)"


def _number_of(label):
    """The leading number of a time or size label ('8orbits' -> 8.0)."""
    if isinstance(label, (int, float)):
        return float(label)
    s = str(label)
    return float(s.rstrip("abcdefghijklmnopqrstuvwxyz"))


def validate_config(cfg, schema):
    """Validate ``cfg`` against the schema (filling in defaults), then the checks a schema cannot express.

    Raises WorkflowError with one line naming the offending key, before any job is scheduled.
    """
    try:
        validate(cfg, schema)
    except WorkflowError as e:
        import jsonschema

        err = e.__cause__ or e.__context__
        if not isinstance(err, jsonschema.exceptions.ValidationError):
            raise
        key = _format_path(err.absolute_path)
        if err.validator == "additionalProperties":
            msg = f"config error at {key}: {err.message}"
        else:
            desc = err.schema.get("description", "")
            if not desc and err.parent is not None:
                desc = err.parent.schema.get("description", "")
            why = "is not valid" if err.validator in ("pattern", "oneOf") else f"is not valid ({err.message})"
            msg = f"config error: {key} = {err.instance!r} {why}" + (f"; expected {desc}" if desc else "")
        raise WorkflowError(msg) from None
    d = cfg["disc"]
    if not d["R_in_au"] < d["R_out_au"]:
        raise WorkflowError(f"config error: disc.R_in_au = {d['R_in_au']} must be smaller than "
                            f"disc.R_out_au = {d['R_out_au']}")
    if not d["r_acc_au"] < d["R_in_au"]:
        raise WorkflowError(f"config error: disc.r_acc_au = {d['r_acc_au']} must be smaller than "
                            f"disc.R_in_au = {d['R_in_au']}")
    for k in ("file", "infile"):  # else Snakemake would quietly set up and relax a disc instead (gas.smk)
        path = cfg["initial_gas"][k]
        if path and not os.path.isfile(path):
            raise WorkflowError(f"config error: initial_gas.{k} = {path!r}: no such file (relative to the "
                                f"working directory {os.getcwd()})")
    if cfg["initial_gas"]["infile"] and not cfg["initial_gas"]["file"]:
        raise WorkflowError("config error: initial_gas.infile is set but initial_gas.file is not")
    for i, s in enumerate(cfg["dust"]["sizes"]):
        if not _number_of(s) > 0:
            raise WorkflowError(f"config error: dust.sizes[{i}] = {s!r}: a grain size must be > 0")
    for sec in ("relax", "dust"):
        for k in ("duration", "dt_out"):
            if not _number_of(cfg[sec][k]) > 0:
                raise WorkflowError(f"config error: {sec}.{k} = {cfg[sec][k]!r}: a time must be > 0")
    try:
        from dustsph.config import PHYSICS_PARAMS
        from dustsph.units import parse_length_cm
    except ImportError:  # pragma: no cover - dustsph not importable by this Python: the jobs will say so
        PHYSICS_PARAMS = parse_length_cm = None
    if parse_length_cm is not None:  # '1mm' and '1000um' would be the same run twice (and one summary row)
        seen = []
        for i, s in enumerate(cfg["dust"]["sizes"]):
            cm = parse_length_cm(s)
            for j, (t, tcm) in enumerate(seen):
                if math.isclose(cm, tcm, rel_tol=1e-9):
                    raise WorkflowError(f"config error: dust.sizes[{i}] = {s!r} is the same grain size as "
                                        f"dust.sizes[{j}] = {t!r}")
            seen.append((s, cm))
    if PHYSICS_PARAMS is not None:
        for k in cfg["physics"]:
            if k not in PHYSICS_PARAMS:
                raise WorkflowError(f"config error: physics.{k} is not a dustsph physics parameter; allowed: "
                                    + ", ".join(sorted(PHYSICS_PARAMS)))
        managed = {"grain_size_cm": "dust.sizes", "grain_density_gcc": "dust.grain_density_gcc",
                   "drag_scheme": "dust.drag", "backreaction": "dust.backreaction", "zeta": "disc.zeta",
                   "av_beta": "disc.av_beta", "av_switch": "disc.av_switch"}
        for k, where in managed.items():
            if k in cfg["physics"]:
                raise WorkflowError(f"config error: physics.{k}: set it as {where} instead")


validate_config(config, "../schemas/config.schema.yaml")


# ------------------------------------------------------------------------------------------------ names
SIZES = list(config["dust"]["sizes"])
SIZE_RE = r"([0-9]+\.?[0-9]*|\.[0-9]+)(nm|um|mm|cm|m|km)"

wildcard_constraints:
    size=SIZE_RE,

# the figures of `dustsph plot` (BF05 Figs. 1-6 and our Fig. 7)
FIGURES = ["fig1_faceon", "fig2_edgeon", "fig3_mu_contours", "fig4_dust_to_gas", "fig5_vertical_profiles",
           "fig6_vz_contours", "fig7_radial_drift"]

# Software: the rules call `python -m dustsph.cli` and `python workflow/scripts/provenance.py`. `python` is
# the interpreter that runs Snakemake (its bin folder goes first on PATH, also inside SLURM jobs), or the
# conda environment's with --sw-deployment-method conda (workflow/envs/dustsph.yaml; dustsph via PYTHONPATH).
REPO = Path(workflow.basedir).resolve()
_pythonpath = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p and p != str(REPO)]
os.environ.update({"PATH": os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]),
                   "PYTHONPATH": os.pathsep.join([str(REPO)] + _pythonpath)})
PROVENANCE_SCRIPT = str(REPO / "workflow" / "scripts" / "provenance.py")
ENV = "../envs/dustsph.yaml"


# ------------------------------------------------------------------------------------------------ paths
RESULTS = config["results"].rstrip("/")


def _digest(obj):
    return hashlib.sha1(json.dumps(obj, sort_keys=True).encode()).hexdigest()[:10]


def stage_config(stage, size=None):
    """The part of the config that determines a stage's outputs (recorded in them as provenance)."""
    c = {"disc": config["disc"], "physics": config["physics"]}
    if config["initial_gas"]["file"]:  # the gas comes from that file (rule import_gas), not from `disc`
        c["initial_gas"] = config["initial_gas"]
    if stage in ("relax", "dust", "reduce", "figures", "summary"):
        c["relax"] = {k: v for k, v in config["relax"].items() if k != "resources"}
    if stage in ("dust", "reduce", "figures", "summary"):
        c["dust"] = {k: v for k, v in config["dust"].items() if k not in ("resources", "sizes")}
        c["dust"]["size"] = size
    if stage in ("reduce", "figures"):
        c["reduce"] = {k: v for k, v in config["reduce"].items() if k != "resources"}
    if stage in ("figures", "summary"):  # all sizes (the summary does not depend on the reduction)
        c["dust"]["sizes"] = SIZES
        del c["dust"]["size"]
    return c


# Run directories hold the restart snapshots. They are NOT declared outputs (Snakemake deletes the declared
# outputs of an incomplete job), so a killed job resumes there. Their names carry a digest of everything that
# determines the run, so a changed config never resumes from a stale run.
RELAX_RUNDIR = f"{RESULTS}/runs/relax-{_digest(stage_config('relax'))}"


def dust_rundir(wildcards):
    return f"{RESULTS}/runs/dust/{wildcards.size}-{_digest(stage_config('dust', wildcards.size))}"


PATHS = {
    "gas_ic": f"{RESULTS}/gas/disc_ic.h5",
    "relaxed": f"{RESULTS}/gas/relaxed.h5",
    "dust_ic": f"{RESULTS}/dust/{{size}}/ic.h5",
    "final": f"{RESULTS}/dust/{{size}}/final.h5",
    "snapshots": f"{RESULTS}/dust/{{size}}/snapshots",
    "reduced": f"{RESULTS}/reduce/{{size}}.nc",
    "figures": f"{RESULTS}/figures",
    "study": f"{RESULTS}/config/study.yaml",
    "summary": f"{RESULTS}/summary",
    "summary_txt": f"{RESULTS}/summary/run_summary.txt",
    "summary_json": f"{RESULTS}/summary/run_summary.json",
}


def log_path(name, per_size=False):
    """Logs sit beside the outputs of their stage."""
    if per_size:
        return f"{RESULTS}/dust/{{size}}/{name}.log"
    return f"{RESULTS}/{'gas' if name in ('setup_gas', 'relax_gas', 'import_gas') else 'logs'}/{name}.log"


def provenance_arg(stage, rule):
    """Params for the provenance stamp: the stage's config as JSON (a change reruns only what it affects)."""

    def f(wildcards):
        return json.dumps({"rule": rule, "wildcards": dict(wildcards),
                           "config": stage_config(stage, getattr(wildcards, "size", None))}, sort_keys=True)

    return f


def set_args(settings):
    """`--set key=value` for each item of a dict (booleans as true/false)."""
    out = []
    for k, v in settings.items():
        v = str(v).lower() if isinstance(v, bool) else v
        out.append(f"--set {k}={v}")
    return " ".join(out)


def res(section, key, attempt=1):
    r = config[section]["resources"]
    return r[key] * attempt if key == "runtime" else r[key]

