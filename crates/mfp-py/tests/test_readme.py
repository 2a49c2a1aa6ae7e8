"""The README's python code blocks run as written (in order, one namespace)."""

import pathlib
import re

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"


def python_blocks():
    return re.findall(r"^```python\n(.*?)^```", README.read_text(encoding="utf-8"), re.S | re.M)


def test_readme_has_examples():
    assert len(python_blocks()) >= 3


def test_readme_examples_run():
    namespace = {"__name__": "readme"}
    for i, block in enumerate(python_blocks()):
        code = compile(block, f"{README}:block{i}", "exec")
        exec(code, namespace)
