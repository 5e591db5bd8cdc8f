# Helpers shared by all rules: config validation, every output path, the command lines' fixed parts.
# No physics here: the rules call the `dustsph` command line, which does all the work.

import hashlib
import json
import os
import sys
from pathlib import Path

from snakemake.exceptions import WorkflowError


# ------------------------------------------------------------------------------------------------ config
REPO = Path(workflow.basedir).resolve()
if str(REPO) not in sys.path:  # the checks below are dustsph's own (its parameter tables)
    sys.path.insert(0, str(REPO))

from dustsph.study import reduce_args, validate_study

# the study schema (workflow/schemas/config.schema.yaml, with the disc, physics and reduce keys from dustsph's
# parameter tables) fills in the defaults; a bad value stops Snakemake here with one line naming the key
try:
    validate_study(config)
except ValueError as e:
    raise WorkflowError(str(e)) from None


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
_pythonpath = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p and p != str(REPO)]
os.environ.update({"PATH": os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]),
                   "PYTHONPATH": os.pathsep.join([str(REPO)] + _pythonpath)})
PROVENANCE_SCRIPT = str(REPO / "workflow" / "scripts" / "provenance.py")
ENV = "../envs/dustsph.yaml"


# ------------------------------------------------------------------------------------------------ paths
RESULTS = config["results"].rstrip("/")


def _digest(obj):
    return hashlib.sha1(json.dumps(obj, sort_keys=True).encode()).hexdigest()[:10]


# keys that say how a run is executed, not what it computes: left out of the digests and the provenance, so
# that changing them resumes the same runs
RUN_ONLY = ("resources", "checkpoint_every")


def stage_config(stage, size=None):
    """The part of the config that determines a stage's outputs (recorded in them as provenance)."""
    c = {"disc": config["disc"], "physics": config["physics"]}
    if config["initial_gas"]["file"]:  # the gas comes from that file (rule import_gas), not from `disc`
        c["initial_gas"] = config["initial_gas"]
    if stage in ("relax", "dust", "reduce", "figures", "summary"):
        c["relax"] = {k: v for k, v in config["relax"].items() if k not in RUN_ONLY}
    if stage in ("dust", "reduce", "figures", "summary"):
        c["dust"] = {k: v for k, v in config["dust"].items() if k not in RUN_ONLY + ("sizes",)}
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
    "run_summary": f"{RESULTS}/summary/runs/{{size}}.json",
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


def checkpoint_arg(section):
    """`--checkpoint-every T` of a simulation stage (relax, dust), or nothing. The rules take it as a resource,
    not a param: params are a rerun trigger, and a changed checkpoint interval must not rerun finished jobs."""
    every = config[section]["checkpoint_every"]
    return f"--checkpoint-every {every}" if every else ""


def res(section, key, attempt=1):
    r = config[section]["resources"]
    return r[key] * attempt if key == "runtime" else r[key]

