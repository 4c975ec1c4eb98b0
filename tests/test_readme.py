"""The README's Python example runs as printed."""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def test_the_readme_example_runs(capsys: pytest.CaptureFixture[str]) -> None:
    text = README.read_text()
    assert text.index("make demo") < text.index("```python")
    assert "make test" in text.split("```python")[0]
    example = re.search(r"```python\n(.*?)```", text, re.DOTALL)
    assert example is not None
    assert len(example.group(1).splitlines()) <= 10
    exec(compile(example.group(1), str(README), "exec"), {})
    assert "joint1" in capsys.readouterr().out
