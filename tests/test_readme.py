"""The README's snippets run as written (core snippet plainly, console one with a viewer)."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def snippets() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_has_the_two_commands():
    text = README.read_text()
    assert "```bash\nbash scripts/dev.sh demo\n```" in text
    assert "```bash\nbash scripts/dev.sh test\n```" in text
    # CI runs the README's test command verbatim
    ci = (README.parent / ".ci" / "run").read_text()
    assert "\nbash scripts/dev.sh test\n" in ci


def test_core_snippet_runs(capsys):
    code = snippets()[0]
    assert "napari_api" not in code
    exec(compile(code, "README core snippet", "exec"), {})
    assert "mean D" in capsys.readouterr().out


def test_console_snippet_runs(make_napari_viewer):
    code = snippets()[1]
    viewer = make_napari_viewer(show=True)
    scope = {"viewer": viewer}
    exec(compile(code, "README console snippet", "exec"), scope)
    assert "chest" in scope and scope["chest"].layer in viewer.layers
    assert scope["view"].result.image.mask.any()
