"""The study configuration of the workflow (``config.yaml``): its JSON schema and its checks.

The schema is ``workflow/schemas/config.schema.yaml`` with the keys of three blocks generated from the
parameter tables (:mod:`dustsph.params`), so that the workflow checks exactly what the code accepts:
``disc`` from :class:`dustsph.setups.disc.Params`, ``physics`` from :class:`dustsph.config.Physics` and
``reduce`` from :class:`dustsph.analysis.grid.GridSpec` (plus its ``resources``). The defaults of ``disc``
and ``reduce`` are those of the repository's ``config.yaml`` (the default study); physics keys have none
(an absent key takes the code's default). :func:`check_study` adds what a schema cannot express (one key
against another, duplicate grain sizes), with one-line messages naming the key.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parent.parent
SCHEMA_PATH = REPO / "workflow" / "schemas" / "config.schema.yaml"
CONFIG_PATH = REPO / "config.yaml"

#: physics keys the study sets in another block
MANAGED = {
    "grain_size_cm": "dust.sizes",
    "grain_density_gcc": "dust.grain_density_gcc",
    "drag_scheme": "dust.drag",
    "backreaction": "dust.backreaction",
    "zeta": "disc.zeta",
    "av_beta": "disc.av_beta",
    "av_switch": "disc.av_switch",
    "av_noise": "disc.av_noise",
}


def study_schema(schema_path=SCHEMA_PATH, config_path=CONFIG_PATH) -> dict:
    """The study's JSON schema: the YAML file with the ``disc``, ``physics`` and ``reduce`` keys from the
    parameter tables."""
    from .analysis.grid import GridSpec
    from .config import Physics
    from .params import json_schema
    from .setups.disc import Params as DiscParams

    schema = yaml.safe_load(Path(schema_path).read_text())
    study = (
        yaml.safe_load(Path(config_path).read_text()) if config_path and Path(config_path).is_file() else {}
    )
    props = schema["properties"]
    props["disc"]["properties"] = json_schema(DiscParams, (study or {}).get("disc"))["properties"]
    physics = json_schema(Physics)["properties"]
    for node in physics.values():
        del node["default"]  # an absent key takes the code's default; no key is filled in
    props["physics"]["properties"] = (
        physics  # the MANAGED keys are refused by check_study, naming their block
    )
    reduce_ = props["reduce"]
    resources = reduce_["properties"]["resources"]
    reduce_["properties"] = {
        **json_schema(GridSpec, (study or {}).get("reduce"))["properties"],
        "resources": resources,
    }
    return schema


def validate_study(cfg: dict, schema: dict | None = None) -> dict:
    """Validate ``cfg`` in place against the study schema, filling in the schema's defaults (as Snakemake's
    ``validate`` does), then :func:`check_study`. Raises ValueError with one line naming the key."""
    import jsonschema
    from jsonschema import Draft202012Validator, validators

    schema = study_schema() if schema is None else schema
    props = Draft202012Validator.VALIDATORS["properties"]

    def set_defaults(validator, properties, instance, sub):
        if isinstance(instance, dict):
            for name, node in properties.items():
                if "default" in node:
                    instance.setdefault(name, copy.deepcopy(node["default"]))
        yield from props(validator, properties, instance, sub)

    validator = validators.extend(Draft202012Validator, {"properties": set_defaults})(schema)
    _refuse_non_finite(cfg, [])  # NaN passes every bound of a JSON schema (all comparisons are false)
    try:
        validator.validate(cfg)
    except jsonschema.exceptions.ValidationError as err:
        _table_error(cfg, err)  # the table's own message where the key is one of a table's
        raise ValueError(format_validation_error(err)) from None
    check_study(cfg)
    return cfg


def _refuse_non_finite(node, path: list) -> None:
    """Raise ValueError naming the first number in ``node`` that is NaN or infinite (YAML .nan, .inf)."""
    if isinstance(node, float) and not math.isfinite(node):
        raise ValueError(f"config error: {_path(path)} = {node!r} is not valid; expected a finite number")
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for k, v in items:
        _refuse_non_finite(v, [*path, k])


def _table_error(cfg: dict, err) -> None:
    """Raise the parameter table's message (key, value, what is allowed) for a schema error inside the
    disc, physics or reduce block, if the table refuses the value too."""
    from .analysis.grid import GridSpec
    from .config import Physics
    from .setups.disc import Params as DiscParams

    path = list(err.absolute_path)
    tables = {"disc": DiscParams, "physics": Physics, "reduce": GridSpec}
    if len(path) < 2 or path[0] not in tables or not isinstance(cfg.get(path[0]), dict):
        return
    block = {k: v for k, v in cfg[path[0]].items() if k != "resources"}
    try:
        tables[path[0]].from_dict({path[1]: block[path[1]]}, where=f"{path[0]}.")
    except (ValueError, KeyError) as e:
        if isinstance(e, ValueError):
            raise ValueError(f"config error: {e}") from None


def format_validation_error(err) -> str:
    """One line for a jsonschema ValidationError, naming the key and what it allows."""
    key = _path(err.absolute_path)
    if err.validator == "additionalProperties" and isinstance(err.instance, dict):
        known = list(err.schema.get("properties") or {})
        unknown = [k for k in err.instance if k not in known]
        if unknown:
            where = f"{key}." if err.absolute_path else ""
            return f"config error: {where}{unknown[0]} is not a known key" + (
                f"; allowed: {', '.join(known)}" if known else ""
            )
        return f"config error at {key}: {err.message}"
    desc = err.schema.get("description", "")
    if not desc and err.parent is not None:
        desc = err.parent.schema.get("description", "")
    why = "is not valid" if err.validator in ("pattern", "oneOf") else f"is not valid ({err.message})"
    text = f"config error: {key} = {err.instance!r} {why}" + (f"; expected {desc}" if desc else "")
    return " ".join(text.split())  # one line: the schema's folded descriptions end in a newline


def _path(path) -> str:
    """'dust.sizes[0]' from a jsonschema error path."""
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "(top level)"


def _number_of(label) -> float:
    """The leading number of a time or size label ('8orbits' -> 8.0)."""
    if isinstance(label, (int, float)):
        return float(label)
    return float(str(label).rstrip("abcdefghijklmnopqrstuvwxyz"))


def check_study(cfg: dict) -> None:
    """The checks of a (schema-validated) study configuration that a schema cannot express; raises
    ValueError with a one-line 'config error: ...' naming the key."""
    from .analysis.grid import GridSpec
    from .config import Physics
    from .setups.disc import Params as DiscParams
    from .units import parse_length_cm, parse_wall_time

    try:
        DiscParams.from_dict(cfg["disc"], where="disc.")
        Physics.from_dict(cfg["physics"], where="physics.")
        GridSpec.from_dict({k: v for k, v in cfg["reduce"].items() if k != "resources"}, where="reduce.")
    except ValueError as e:
        raise ValueError(f"config error: {e}") from None
    for k, where in MANAGED.items():
        if k in cfg["physics"]:
            raise ValueError(f"config error: physics.{k}: set it as {where} instead")
    seen = []
    for i, s in enumerate(cfg["dust"]["sizes"]):
        if not _number_of(s) > 0:
            raise ValueError(f"config error: dust.sizes[{i}] = {s!r}: a grain size must be > 0")
        cm = parse_length_cm(s)
        for j, (t, tcm) in enumerate(seen):  # '1mm' and '1000um' would be the same run twice
            if math.isclose(cm, tcm, rel_tol=1e-9):
                raise ValueError(
                    f"config error: dust.sizes[{i}] = {s!r} is the same grain size as dust.sizes[{j}] = {t!r}"
                )
        seen.append((s, cm))
    for sec in ("relax", "dust"):
        for k in ("duration", "dt_out"):
            if not (math.isfinite(_number_of(cfg[sec][k])) and _number_of(cfg[sec][k]) > 0):
                raise ValueError(f"config error: {sec}.{k} = {cfg[sec][k]!r}: a time must be finite and > 0")
        if cfg[sec]["checkpoint_every"]:
            try:
                parse_wall_time(cfg[sec]["checkpoint_every"])
            except ValueError as e:
                raise ValueError(f"config error: {sec}.checkpoint_every: {e}") from None
    red, disc = cfg["reduce"], cfg["disc"]
    if red.get("r_spacing") == "log" and red.get("r_min_au") == 0:
        raise ValueError(
            "config error: reduce.r_min_au = 0 needs reduce.r_spacing: linear (log-spaced R from 0)"
        )
    if not (cfg.get("initial_gas") or {}).get("file"):  # else the radii come from that file's disc
        lo = red["r_min_au"] if red.get("r_min_au") is not None else disc["R_in_au"]
        hi = red["r_max_au"] if red.get("r_max_au") is not None else disc["R_out_au"]
        if not lo < hi:
            raise ValueError(
                f"config error: reduce.r_min_au = {lo:g} must be smaller than reduce.r_max_au = {hi:g} "
                "(unset values: the disc's R_in_au and R_out_au)"
            )
    initial = cfg.get("initial_gas") or {}
    for k in ("file", "infile"):  # else Snakemake would quietly set up and relax a disc instead (gas.smk)
        path = initial.get(k)
        if path and not Path(path).is_file():
            raise ValueError(
                f"config error: initial_gas.{k} = {path!r}: no such file (relative to the working "
                f"directory {Path.cwd()})"
            )
    if initial.get("infile") and not initial.get("file"):
        raise ValueError("config error: initial_gas.infile is set but initial_gas.file is not")


def reduce_args(cfg: dict) -> str:
    """The `dustsph reduce` grid options of the study's ``reduce`` block."""
    from .analysis.grid import GridSpec

    return GridSpec.from_dict({k: v for k, v in cfg["reduce"].items() if k != "resources"}).cli_args()
