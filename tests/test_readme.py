"""The README's fifteen-line example runs and prints what the README says."""
import pathlib
import re

import pytest

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"


def test_fifteen_line_example(capsys):
    code = re.search(r"```python\n(.*?)```", README.read_text(), re.S).group(1)
    assert len(code.strip().splitlines()) <= 15
    namespace = {}
    exec(compile(code, "README.md", "exec"), namespace)
    plateau, energy, *_ = capsys.readouterr().out.split("\n")
    assert float(plateau) == pytest.approx(40.2, rel=0.005)      # rho c A v0 / 2 = 40.21 N
    assert float(energy) == pytest.approx(0.9955 - 1.0, abs=5e-4)   # drift: 0.45 % lost
    res = namespace["res"]
    assert res.residual.max() <= 1e-8 and res.penetration.max() <= 1e-12
