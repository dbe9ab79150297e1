"""The README's snippets run as written (core snippet plainly, console one with a viewer)."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def snippets() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def snippet(marker: str) -> str:
    (code,) = [c for c in snippets() if marker in c]
    return code


def test_readme_has_the_two_commands():
    text = README.read_text()
    assert "```bash\nbash scripts/dev.sh demo\n```" in text
    assert "```bash\nbash scripts/dev.sh test\n```" in text
    # CI runs the README's test command verbatim
    ci = (README.parent / ".ci" / "run").read_text()
    assert "\nbash scripts/dev.sh test\n" in ci


def test_core_snippet_runs(capsys):
    code = snippet("import napari_curved_sections as ncs")
    assert "napari_api" not in code
    exec(compile(code, "README core snippet", "exec"), {})
    assert "mean D" in capsys.readouterr().out


def test_console_snippet_runs(make_napari_viewer):
    code = snippet("napari_api as nc")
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


def test_readme_install_and_open_lines():
    text = README.read_text()
    assert 'pip install "napari-curved-sections[scans,vessel]"' in text
    assert 'viewer.open("x.nii.gz", plugin="napari-curved-sections")' in text
    import tomllib

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"
    ]
    assert {"scans", "vessel"} <= set(extras)


def test_readme_figures_have_visible_captions():
    text = README.read_text()
    figures = list(re.finditer(r"!\[[^\]]*\]\(([^)]+)\)\n", text, flags=re.S))
    assert len(figures) >= 2
    for m in figures:
        assert (ROOT / m.group(1)).is_file(), m.group(1)
        after = text[m.end() :].lstrip("\n")
        assert after.startswith("*") and not after.startswith("**"), m.group(1)


def test_readme_shortcut_table_lists_every_bound_key():
    text = README.read_text()
    table = text[text.index("## Keyboard shortcuts") :].split("\n## ")[0]
    keys = set()
    for f in (ROOT / "src").rglob("*.py"):
        keys.update(re.findall(r"bind_key\(\s*\"([^\"]+)\"", f.read_text()))
    assert keys, "no key bindings found"
    for key in keys:
        shown = key.replace("Control", "Ctrl").replace("-", "+")
        assert f"| {shown} |" in table or f"| `{shown}` |" in table, key
