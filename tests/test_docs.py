"""The code in README.md and docs/architecture.md runs as written."""

import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def python_blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(), re.S)


def test_readme_example_runs():
    ns: dict = {}
    exec(python_blocks(ROOT / "README.md")[0], ns)
    assert ns["sim"].time > 0.99 and np.isfinite(ns["sim"].data.qpos).all()


def test_plugin_law_example_works(a1):
    ns: dict = {}
    exec(python_blocks(ROOT / "docs" / "architecture.md")[0], ns)
    law = ns["SaturatingPD"](a1.torque_limits)
    from hiercontrol.references import TrotReference
    from hiercontrol.types import Command

    ref = TrotReference(a1).query(np.zeros(1), Command.forward(1.0))
    ref.tau_ff = None
    tau = law.torque(ref.q - 10.0, ref.qd, ref, law.nominal(1))
    assert law.affine(ref, law.nominal(1)) is None
    assert np.all(np.abs(tau) < a1.torque_limits)  # tanh saturates below the limit
    assert np.all(np.abs(tau) > 0.9 * a1.torque_limits)
