"""The parameter tables (dustsph.params): checked construction, the --set parser, the JSON schema of the
workflow blocks and the docs rows all come from the same fields; every error names the key and what it
allows."""

import dataclasses

import jsonschema
import pytest

from dustsph import setups
from dustsph.analysis.grid import GridSpec
from dustsph.config import Physics, apply_settings
from dustsph.params import describe, json_schema, parse_setting
from dustsph.setups.disc import Params as DiscParams


def test_defaults_and_round_trip():
    ph = Physics()
    assert ph.kernel == "M4" and ph.box == (0.0, 0.0, 0.0)
    d = ph.to_dict()
    assert d["box"] == [0.0, 0.0, 0.0]
    assert Physics.from_dict(d) == ph
    assert Physics.from_dict({"hfact": 1}).hfact == 1.0 and isinstance(
        Physics.from_dict({"hfact": 1}).hfact, float
    )


@pytest.mark.parametrize(
    "values,message",
    [
        ({"kernel": "M5"}, "kernel = 'M5' is not allowed: expected one of M4, M6"),
        ({"hfact": -1}, "hfact = -1 is not allowed: expected a number > 0"),
        ({"hfact": float("nan")}, "hfact = nan is not allowed"),
        ({"gradh": 1}, "gradh = 1 is not allowed: expected true or false"),
        ({"drag_substeps": 2.5}, "drag_substeps = 2.5 is not allowed: expected an integer >= 0"),
        ({"box": [1.0, 2.0]}, "box = [1.0, 2.0] is not allowed: expected three numbers >= 0"),
        ({"box": [1.0, -2.0, 0.0]}, "box = [1.0, -2.0, 0.0] is not allowed"),
        ({"hfactor": 1.2}, "unknown parameter hfactor; allowed: eos, cs0"),
        (
            {"h_over_cs_ts_warn": 1.5},
            "h_over_cs_ts_warn = 1.5 is not allowed: expected a number >= 0 and <= 1",
        ),
    ],
)
def test_errors_name_the_key_and_what_is_allowed(values, message):
    with pytest.raises(ValueError) as e:
        Physics.from_dict(values)
    assert message in str(e.value)
    with pytest.raises(ValueError, match="physics."):
        Physics.from_dict(values, where="physics.")


def test_set_parser_converts_and_checks():
    assert parse_setting(Physics, "gradh", "on") is True
    assert parse_setting(Physics, "box", "1,2,3") == (1.0, 2.0, 3.0)
    assert parse_setting(Physics, "box", "[1, 2, 3]") == (1.0, 2.0, 3.0)
    assert parse_setting(Physics, "drag_substeps", "5") == 5
    assert parse_setting(GridSpec, "r_min_au", "none") is None
    for key, text in (
        ("hfact", "big"),
        ("hfact", "-1"),
        ("kernel", "M5"),
        ("drag_substeps", "1.5"),
        ("box", "1,2"),
    ):
        with pytest.raises(ValueError, match=f"--set {key}="):
            parse_setting(Physics, key, text)
    phys, target = {}, {}
    apply_settings(["N_gas=300", "kernel=M6", "physics.hfact=1.3"], DiscParams, target, phys)
    assert target == {"N_gas": 300} and phys == {"kernel": "M6", "hfact": 1.3}
    with pytest.raises(ValueError, match="unknown parameter 'N_gaz'; allowed: "):
        apply_settings(["N_gaz=3"], DiscParams, target, phys)


def test_cross_checks_of_a_family():
    with pytest.raises(ValueError, match="disc.R_in_au = 300 must be smaller than disc.R_out_au = 300"):
        DiscParams.from_dict({"R_in_au": 300.0, "R_out_au": 300.0}, where="disc.")
    with pytest.raises(ValueError, match="r_acc_au = 6 must be smaller than R_in_au = 5"):
        DiscParams.from_dict({"R_in_au": 5.0, "r_acc_au": 6.0})
    with pytest.raises(ValueError, match="r_min_au = 50 must be smaller than r_max_au = 20"):
        GridSpec.from_dict({"r_min_au": 50.0, "r_max_au": 20.0})
    with pytest.raises(ValueError, match="R_in_au"):
        setups.make("disc", ["R_in_au=400"])


@pytest.mark.parametrize("table", [Physics, DiscParams, GridSpec])
def test_json_schema_accepts_the_defaults_and_refuses_what_the_table_refuses(table):
    schema = json_schema(table)
    defaults = {f.name: f.default for f in dataclasses.fields(table)}
    instance = {k: list(v) if isinstance(v, tuple) else v for k, v in defaults.items()}
    jsonschema.validate(instance, schema)
    assert set(schema["properties"]) == set(defaults)
    for row in describe(table):
        f = next(f for f in dataclasses.fields(table) if f.name == row["name"])
        bad = _bad_value(f)
        if bad is None:
            continue
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate({**instance, f.name: bad}, schema)
        with pytest.raises(ValueError, match=f.name):
            table.from_dict({f.name: bad})
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({**instance, "no_such_key": 1}, schema)


def _bad_value(f):
    m = f.metadata
    if m["choices"]:
        return "not-a-choice"
    if f.default is not None and isinstance(f.default, bool):
        return "yes"
    for k in ("gt", "ge"):
        if m[k] is not None:
            return m[k] - 1
    return None
