"""The README's Python example runs as written, and its commands exist."""

import re
from pathlib import Path

import numpy as np

from lindelta.cli import build_parser

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def test_readme_python_example_runs(capsys):
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    assert blocks, "README has no Python example"
    ns: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), ns)
    out = capsys.readouterr().out
    rmse = np.array([float(x) for x in re.findall(r"[-+0-9.eE]+", out)[-3:]])
    # the example is the paper's CTC run: its RMSE is the README table's CTC column
    np.testing.assert_allclose(rmse, [1.1941e-05, 2.0792e-03, 2.8836e-05], rtol=1e-3)
    assert ns["M"].shape == (3, 3) and ns["G"].shape == (3,)


def test_readme_commands_are_real_subcommands():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for cmd in re.findall(r"^    lindelta ([a-z-]+)", README, flags=re.M):
        assert cmd in sub.choices, cmd
