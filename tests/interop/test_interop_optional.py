"""sarracen stays optional: dustsph imports and runs without it, and says how to get it when it is needed."""

from __future__ import annotations

import subprocess
import sys

import pytest

from dustsph.cli import main


def test_importing_interop_does_not_import_sarracen():
    code = "import sys, dustsph.interop, dustsph.summary, dustsph.cli; assert 'sarracen' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_without_sarracen(snapshots, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "sarracen", None)  # `import sarracen` raises ImportError
    from dustsph.interop import to_sarracen, write_phantom

    with pytest.raises(ImportError, match=r"pip install 'dustsph\[interop\]'"):
        to_sarracen(snapshots["1mm"])
    with pytest.raises(ImportError, match="sarracen"):
        write_phantom(snapshots["1mm"], tmp_path / "d_00000")
    assert main(["export", str(snapshots["1mm"]), "-o", str(tmp_path / "d_00000")]) == 2
    assert "dustsph[interop]" in capsys.readouterr().err
    assert not (tmp_path / "d_00000").exists()
    # the summary needs no sarracen
    assert main(["summary", str(snapshots["1mm"])]) == 0
