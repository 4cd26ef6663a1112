"""The ten-line example of docs/python.md runs as written (so the document cannot go stale)."""

import re
import sys
from pathlib import Path
from unittest import mock

from conftest import ROOT

DOC = ROOT / "docs" / "python.md"


def example():
    text = DOC.read_text()
    section = text.split("## In ten lines", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    return code


def test_the_example_has_at_most_ten_lines():
    lines = [ln for ln in example().splitlines() if ln.strip()]
    assert 0 < len(lines) <= 10, len(lines)


def test_the_example_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    try:
        import matplotlib

        matplotlib.use("Agg")
        real = True
    except ImportError:
        # without matplotlib the plotting calls go to a stand-in; everything they are given is
        # computed for real
        real = False
        plt = mock.MagicMock()
        axes = mock.MagicMock()
        axes.__iter__.return_value = iter([mock.MagicMock(), mock.MagicMock()])
        plt.subplots.return_value = (mock.MagicMock(), axes)
        mpl = mock.MagicMock(pyplot=plt)
        monkeypatch.setitem(sys.modules, "matplotlib", mpl)
        monkeypatch.setitem(sys.modules, "matplotlib.pyplot", plt)
    namespace = {}
    exec(compile(example(), str(DOC), "exec"), namespace)
    run = namespace["run"]
    assert run.status == "completed"
    assert Path("runs/db/energy.csv").exists()
    if real:
        assert Path("dam_break.png").stat().st_size > 10_000
