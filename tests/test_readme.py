"""The README's Python examples run: the ``>>>`` examples of its ```python blocks, as doctests.

All the examples of the file form one doctest, in reading order and in one namespace (a block may
use the names an earlier block defined), reported at their README line numbers. Blocks of other
languages (```sh, ```toml, ...) are not run, nor are lines outside fenced blocks.
"""

from __future__ import annotations

import doctest
import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
PYTHON_INFO = {"python", "py", "pycon"}
_OPENING = re.compile(r"^(?P<indent> *)(?P<fence>`{3,})(?P<info>[^`]*)$")


def python_blocks(markdown: str) -> list[tuple[int, str]]:
    """``(offset, text)`` of each fenced block whose info string is python, py or pycon:
    ``offset`` is the 0-based line index of the block's first line in ``markdown``, ``text`` the
    block with the fence's indentation removed (a block inside a list item is indented)."""
    lines = markdown.splitlines()
    blocks: list[tuple[int, str]] = []
    i = 0
    while i < len(lines):
        opening = _OPENING.match(lines[i])
        if opening is None:
            i += 1
            continue
        indent, fence = len(opening["indent"]), opening["fence"]
        words = opening["info"].split()
        body: list[str] = []
        i += 1
        while i < len(lines):
            stripped = lines[i].strip()
            if len(stripped) >= len(fence) and set(stripped) == {"`"}:
                break
            line = lines[i]
            body.append(line[indent:] if line[:indent].strip() == "" else line.lstrip())
            i += 1
        if words and words[0].lower() in PYTHON_INFO:
            blocks.append((i - len(body), "\n".join(body) + "\n"))
        i += 1  # past the closing fence
    return blocks


def markdown_doctest(markdown: str, name: str) -> doctest.DocTest:
    """One doctest of every ``>>>`` example of the python blocks of ``markdown``."""
    parser = doctest.DocTestParser()
    examples: list[doctest.Example] = []
    for offset, text in python_blocks(markdown):
        for example in parser.get_examples(text, name):
            example.lineno += offset
            examples.append(example)
    return doctest.DocTest(examples, {"__name__": "__main__"}, name, name, 0, markdown)


def run_doctest(test: doctest.DocTest) -> tuple[doctest.TestResults, str]:
    """Run ``test`` (ELLIPSIS, as the docstrings' examples); the results and the failure report."""
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    report: list[str] = []
    results = runner.run(test, out=report.append)
    return results, "".join(report)


SYNTHETIC = """\
# A title

Shell, not run:

```sh
>>> raise SystemExit("a sh block must not run")
```

1. In a list item, a python block indented by three spaces:

   ```python
   >>> answer = 6 * 7
   >>> answer
   42
   ```

Plain code without prompts, nothing to run:

```python
answer = 0
```

And a wrong one (line 26), in the namespace of the first:

````py title="example"
>>> answer
41
````
"""


def test_extractor_finds_the_python_blocks_only() -> None:
    blocks = python_blocks(SYNTHETIC)
    assert [offset for offset, _ in blocks] == [11, 19, 25]
    assert blocks[0][1].startswith(">>> answer = 6 * 7\n")  # the list item's indent removed
    assert blocks[2][1] == ">>> answer\n41\n"


def test_runner_passes_and_fails_the_right_examples() -> None:
    test = markdown_doctest(SYNTHETIC, "SYNTHETIC.md")
    assert [example.lineno + 1 for example in test.examples] == [12, 13, 26]
    results, report = run_doctest(test)
    assert (results.attempted, results.failed) == (3, 1)
    assert 'File "SYNTHETIC.md", line 26' in report
    assert "Expected:\n    41\nGot:\n    42\n" in report  # the first block's name was kept


def test_readme_examples_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    test = markdown_doctest(README.read_text(encoding="utf-8"), str(README))
    if not test.examples:
        pytest.skip("README.md has no >>> example in a ```python block yet")
    monkeypatch.chdir(tmp_path)  # whatever an example writes stays out of the checkout
    results, report = run_doctest(test)
    assert results.failed == 0, report
    assert results.attempted == len(test.examples)
