"""Fixtures of the workflow tests."""

from __future__ import annotations

import pytest


@pytest.fixture
def workdir(tmp_path):
    """An empty working directory for one Snakemake run of the repository's Snakefile."""
    d = tmp_path / "study"
    d.mkdir()
    return d
