"""The documentation: the generated configuration reference agrees with its sources; the example runs."""

from __future__ import annotations

import importlib.util
import runpy
import sys
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
DOCS = REPO / "docs"


def _generator():
    spec = importlib.util.spec_from_file_location("make_config_reference", DOCS / "make_config_reference.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_configuration_reference_matches_schema_and_code():
    """docs/configuration.md is what docs/make_config_reference.py makes of the schema and the code today."""
    gen = _generator()
    assert gen.SCHEMA.is_file(), f"{gen.SCHEMA} is missing"
    fresh = gen.render(gen.SCHEMA)
    current = (DOCS / "configuration.md").read_text()
    assert current == fresh, (
        "docs/configuration.md is out of date with workflow/schemas/config.schema.yaml "
        "or dustsph's parameter tables: run `python docs/make_config_reference.py`"
    )


def test_every_schema_key_and_physics_parameter_is_documented():
    gen = _generator()
    schema = gen.load_schema(gen.SCHEMA)
    text = (DOCS / "configuration.md").read_text()
    leaves = [row[0] for row in gen.walk(schema, schema)]
    assert len(leaves) > 20
    for key in leaves:
        if key.startswith("physics."):  # the physics block's keys are the physics parameters, below
            continue
        assert f"| `{key}` |" in text, key
    import dataclasses

    from dustsph.config import Physics

    for f in dataclasses.fields(Physics):
        assert f"| `{f.name}` |" in text, f.name


FIXTURE = """
title: fixture
type: object
additionalProperties: false
$defs:
  res:
    type: object
    properties:
      threads: {type: integer, minimum: 1, default: 1, description: "threads [-]"}
      mem_mb: {type: integer, default: 100, description: "memory [MB]"}
  when:
    oneOf:
      - {type: number, exclusiveMinimum: 0}
      - {type: string, pattern: "^[0-9]+yr$"}
properties:
  name: {type: string, default: run, description: "a | name"}
  grid:
    type: object
    description: "the grid"
    default: {}
    properties:
      n: {type: integer, minimum: 4, maximum: 64, default: 8, description: "cells [-]"}
      kind: {type: string, enum: [log, linear], default: log, description: "spacing"}
      sizes:
        type: array
        minItems: 1
        items: {type: string, pattern: "^[0-9]+um$"}
        default: [1um, 10um]
        description: "sizes"
      when: {$ref: "#/$defs/when", default: 10yr, description: "a time"}
      res: {$ref: "#/$defs/res", default: {threads: 4}, description: "resources"}
  extra:
    type: object
    default: {}
    description: "free keys"
    additionalProperties: {type: [number, string]}
"""


def test_generator_on_a_small_schema():
    """The JSON-schema conventions: nested objects, $ref with overriding defaults, enum, ranges, oneOf,
    arrays."""
    gen = _generator()
    schema = yaml.safe_load(FIXTURE)
    rows = {r[0]: r[1:] for r in gen.walk(schema, schema)}
    assert rows["name"] == ("string", "run", "", "a | name")
    assert rows["grid.n"] == ("integer", "8", ">= 4; <= 64", "cells [-]")
    assert rows["grid.kind"] == ("string", "log", "one of `log`, `linear`", "spacing")
    assert rows["grid.sizes"][0] == "list of string" and rows["grid.sizes"][1] == "[1um, 10um]"
    assert "at least 1 item(s)" in rows["grid.sizes"][2] and "^[0-9]+um$" in rows["grid.sizes"][2]
    assert rows["grid.when"][0] == "number or string" and rows["grid.when"][1] == "10yr"
    assert "number (> 0)" in rows["grid.when"][2]
    assert rows["grid.res.threads"][1] == "4"  # the parent's default object wins over the $def's default
    assert rows["grid.res.mem_mb"][1] == "100"
    assert rows["extra.<name>"][0] == "number or string"
    md = gen.render_schema(schema)
    assert "### `grid`" in md and "| `grid.res.threads` | integer | `4` | >= 1 | threads [-] |" in md
    assert "a \\| name" in md  # pipes escaped inside table cells
    with pytest.raises(ValueError, match="ref"):
        list(gen.walk({"$ref": "http://example.org/x.json"}, {}))


def test_formats_page_lists_every_netcdf_variable_and_snapshot_dataset():
    from dustsph.analysis.reduce import COORDS, THEORY_VARIABLES, VARIABLES

    text = (DOCS / "formats.md").read_text()
    for name in [*VARIABLES, *THEORY_VARIABLES, *COORDS]:
        assert f"`{name}`" in text, f"netCDF variable {name} is not described in docs/formats.md"
    for name in (
        "position",
        "velocity",
        "mass",
        "smoothing_length",
        "density",
        "id",
        "grain_size_cm",
        "accreted_mass",
        "escaped_count",
        "initial_mass",
        "config",
        "schema_version",
    ):
        assert f"`{name}`" in text, name


def test_doc_pages_link_to_existing_files():
    import re

    for page in DOCS.glob("*.md"):
        for target in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", page.read_text()):
            assert (page.parent / target).exists(), f"{page.name} links to missing {target}"


def test_example_runs_on_the_tiny_study(tiny_study, tmp_path, monkeypatch, capsys):
    """docs/example_reduction.py, run as a script on the tiny study's netCDF reduction."""
    out = tmp_path / "example.png"
    monkeypatch.setattr(sys, "argv", ["example_reduction.py", str(tiny_study["netcdf"]), "-o", str(out)])
    runpy.run_path(str(DOCS / "example_reduction.py"), run_name="__main__")
    import matplotlib.pyplot as plt

    plt.close("all")
    assert out.is_file() and out.stat().st_size > 10_000
    printed = capsys.readouterr().out
    assert "grain 1mm" in printed and f"wrote {out}" in printed
