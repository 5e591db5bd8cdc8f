import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

# The modules of the longest tests, longest first: collected first, so that with the README's `-n 2` (and
# `--dist loadscope --no-loadscope-reorder` from pyproject.toml) the two workers start on them and end near
# together; the real-SLURM module waits on the executor's status checks most of its time, which the other
# worker fills. The order of the rest is pytest's.
LONG_FIRST = (
    "workflow/test_workflow_slurm.py",
    "workflow/test_workflow_study.py",
    "test_cli.py",
    "plots/test_reference.py",
    "test_dustywave.py",
    "workflow/test_workflow_resume.py",
    "test_setups.py",
    "test_interrupt.py",
    "test_drag.py",
)


def pytest_collection_modifyitems(config, items):
    root = Path(__file__).parent
    rank = {root / name: k for k, name in enumerate(LONG_FIRST)}
    gone = [str(p) for p in rank if not p.is_file()]
    if gone:
        raise pytest.UsageError(f"tests/conftest.py LONG_FIRST names missing modules: {', '.join(gone)}")
    items.sort(key=lambda item: rank.get(Path(item.path), len(LONG_FIRST)))
