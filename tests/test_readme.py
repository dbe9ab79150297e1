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


ROOT = README.parent
METHODS = ROOT / "docs" / "methods.md"
PRODUCT = [ROOT / "src", ROOT / "tests", ROOT / "benchmarks", ROOT / "docs", README]


def _product_files():
    for base in PRODUCT:
        files = [base] if base.is_file() else base.rglob("*")
        for f in files:
            if f.is_file() and f.suffix in {".py", ".md", ".yaml", ".toml", ".txt"}:
                yield f


def test_every_methods_citation_has_its_section():
    headings = set(re.findall(r"^#{2,3} (\d+(?:\.\d+)?)\.? ", METHODS.read_text(), flags=re.M))
    cited = set()
    for f in _product_files():
        for ref in re.findall(r"methods §(\d+(?:\.\d+)?)(?:[–-](\d+(?:\.\d+)?))?", f.read_text()):
            cited.update(r for r in ref if r)
    assert cited, "no source comment cites methods §n"
    assert cited <= headings, f"cited but missing in docs/methods.md: {sorted(cited - headings)}"
    required = {"1", "2", "3", "4", "5", "6", "7", "8", "8.1", "8.2", "8.3"}
    required |= {f"4.{i}" for i in range(1, 9)}
    assert required <= headings


def test_nothing_points_outside_the_repository():
    for f in _product_files():
        if f.name == "test_readme.py":
            continue
        text = f.read_text()
        for bad in ("../shared", "SPEC.md", "SPEC §"):
            assert bad not in text, f"{f.relative_to(ROOT)} mentions {bad!r}"
