"""The core's docstring examples run and give what they show (the console API's docs).

Every module outside ``plugin/`` (which needs a viewer) is imported and its examples run
with :mod:`doctest`; an example that should not run carries ``# doctest: +SKIP``.
"""

import doctest
import importlib
import pkgutil

import pytest

import napari_curved_sections as ncs

CORE_MODULES = sorted(
    m.name
    for m in pkgutil.walk_packages(ncs.__path__, prefix="napari_curved_sections.")
    # a __main__ module runs its program on import (python -m): not a module of examples
    if ".plugin" not in m.name and not m.name.endswith(("napari_api", "__main__"))
)


def test_the_core_has_examples():
    found = sum(
        len(t.examples)
        for name in CORE_MODULES
        for t in doctest.DocTestFinder().find(importlib.import_module(name))
    )
    assert found >= 10, found


@pytest.mark.parametrize("name", CORE_MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"
