"""docs/python.md: every Python example runs as it stands, in order, in one namespace."""

import os
import re
from pathlib import Path

from conftest import REPO


def examples():
    text = (REPO / "docs" / "python.md").read_text()
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_the_docs_have_an_example_per_entry_point():
    code = "\n".join(examples())
    for call in ("dmp.fit(", ".rollout(", "dmp.rollout_batch(", "dmp.Executor(", "ex.step(",
                 "dsdnet.generate(", "dsdnet.Dataset.load(", "dsdnet.train(", "dsdnet.Run(",
                 "run.predict(", "dsdnet.evaluate("):
        assert call in code, call


def test_every_docs_example_runs(tmp_path):
    blocks = examples()
    assert len(blocks) >= 9
    here = os.getcwd()
    os.chdir(tmp_path)
    try:
        namespace = {}
        for i, block in enumerate(blocks):
            exec(compile(block, f"docs/python.md, example {i + 1}", "exec"), namespace)
    finally:
        os.chdir(here)
    assert (tmp_path / "py-demo" / "eval-fresh.json").is_file()
