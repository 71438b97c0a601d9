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
    qpos = ns["sim"].data.qpos
    assert ns["sim"].time > 0.99 and np.isfinite(qpos).all()
    assert qpos[0] > 0.5 and qpos[2] > 0.2  # the shipped policy trots forward, upright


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


#: words of the project's tracker, which the code and docs never speak of
TRACKER_WORDS = re.compile(r"\b(issues?|tickets?)\b( \d+)?", re.I)
PRODUCT = ("README.md", "docs", "hiercontrol", "tests", "examples", "experiments", "trained",
           "configs")  # fmt: skip
TEXT = {".md", ".py", ".sh", ".yaml", ".tsv", ".toml", ".txt"}


def test_no_tracker_words_in_code_or_docs():
    files = [ROOT / "README.md"] + [
        p for d in PRODUCT[1:] for p in (ROOT / d).rglob("*") if p.suffix in TEXT and p.is_file()
    ]
    hits = [
        f"{p.relative_to(ROOT)}:{i}: {m.group(0)!r}"
        for p in files
        if p != Path(__file__).resolve()
        for i, line in enumerate(p.read_text(errors="replace").splitlines(), 1)
        for m in [TRACKER_WORDS.search(line)]
        if m
    ]
    assert not hits, "tracker words:\n" + "\n".join(hits[:40])


def test_results_summary_is_one_short_page_whose_links_resolve():
    text = (ROOT / "docs" / "results.md").read_text()
    assert len(text.splitlines()) <= 150
    for target in re.findall(r"\]\(([^)#]+\.md)(?:#[^)]*)?\)", text):
        assert (ROOT / "docs" / target).is_file(), target
