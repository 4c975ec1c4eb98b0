"""The README's Python examples run as printed."""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[2] / "README.md"
EXAMPLES = re.findall(r"```python\n(.*?)```", README.read_text(), re.DOTALL)


def test_the_readme_opens_with_the_two_commands_and_a_short_example() -> None:
    text = README.read_text()
    before_code = text.split("```python")[0]
    assert "make demo" in before_code and "make test" in before_code
    assert len(EXAMPLES[0].splitlines()) <= 10


@pytest.mark.parametrize("example", EXAMPLES, ids=[f"example{i}" for i in range(len(EXAMPLES))])
def test_every_readme_example_runs(example: str) -> None:
    exec(compile(example, str(README), "exec"), {})


def test_every_readme_picture_is_made_by_make_pictures() -> None:
    """Pictures are produced by a command, not by hand: each one the README shows is copied
    into docs/ by the Makefile's ``pictures`` target from an ``ivr-pin`` run's output (the
    recording's, through the rerun viewer's screenshot of it)."""
    shown = set(re.findall(r"!\[[^\]]*\]\((docs/[^)]+)\)", README.read_text()))
    makefile = (README.parent / "Makefile").read_text()
    recipe = makefile.split("\npictures:")[1].split("\n\n")[0]
    made = set(re.findall(r"^\tcp \S+ (docs/\S+)$", recipe, re.MULTILINE))
    assert shown and shown == made
    for picture in shown:
        assert (README.parent / picture).stat().st_size > 10_000
    assert all(
        line.startswith(
            ("\t$(BIN)/ivr-pin ", "\tmkdir", "\tcp ", "\tbash scripts/recording-screenshot ")
        )
        for line in recipe.splitlines()[1:]
    )
