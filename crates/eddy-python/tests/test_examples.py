"""The talk example runs (its short version), and its notebook is the script cell by cell."""

import json
import os
import subprocess
import sys

import pytest

from conftest import ROOT

EXAMPLES = ROOT / "examples" / "python"


def test_the_talk_example_runs(tmp_path):
    pytest.importorskip("matplotlib")
    env = {**os.environ, "EDDY_TALK_QUICK": "1", "EDDY_TALK_OUT": str(tmp_path)}
    result = subprocess.run(
        [sys.executable, str(EXAMPLES / "talk.py")], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stderr
    assert "max |x_numpy − x_eddy|" in result.stdout and "faster" in result.stdout
    assert (tmp_path / "talk.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_notebook_is_the_script():
    sys.path.insert(0, str(EXAMPLES))
    import notebook

    script = (EXAMPLES / "talk.py").read_text()
    on_disk = json.loads((EXAMPLES / "talk.ipynb").read_text())
    assert on_disk == notebook.notebook(script), "talk.ipynb is stale: python examples/python/notebook.py"
    assert [c["cell_type"] for c in on_disk["cells"]].count("code") >= 5
