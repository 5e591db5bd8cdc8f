"""Helpers of the workflow tests: run Snakemake on the repository's Snakefile in a scratch directory."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SNAKEFILE = REPO / "Snakefile"
TINY = Path(__file__).resolve().parent / "tiny.yaml"


def snakemake_cmd(*args) -> list[str]:
    """``python -m snakemake -s Snakefile ARGS`` with the interpreter running the tests."""
    return [sys.executable, "-m", "snakemake", "-s", str(SNAKEFILE), *map(str, args)]


def run_snakemake(workdir, *args, check=True, timeout=900, env=None) -> subprocess.CompletedProcess:
    """Run Snakemake in ``workdir`` and return the finished process (stdout and stderr merged)."""
    e = dict(os.environ)
    e.update(env or {})
    proc = subprocess.run(
        snakemake_cmd(*args),
        cwd=workdir,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        timeout=timeout,
        env=e,
    )
    if check and proc.returncode != 0:
        raise AssertionError(
            f"snakemake {' '.join(map(str, args))} failed ({proc.returncode}):\n{proc.stdout[-6000:]}"
        )
    return proc


def job_counts(output: str) -> dict[str, int]:
    """The 'Job stats' table of a Snakemake (dry) run as {rule: count}."""
    m = re.search(r"Job stats:\n.*?\n-+\s+-+\n(.*?)\ntotal\s+(\d+)", output, re.S)
    assert m, f"no job stats in the output:\n{output[-3000:]}"
    counts = {}
    for line in m.group(1).splitlines():
        name, n = line.split()
        counts[name] = int(n)
    assert sum(counts.values()) == int(m.group(2))
    return counts
