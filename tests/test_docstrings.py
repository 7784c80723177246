"""The docstring examples of every ptlum module, run as tests on the installed modules.

pytest's ``--doctest-modules`` would import each file under its folder's name
(``plant.dynamics`` instead of ``ptlum.plant.dynamics``), a second copy of the
module with its own classes; the standard library's doctest runs here on the
modules as ``import ptlum...`` gives them, with pytest's default option (ELLIPSIS).
"""

from __future__ import annotations

import doctest
import importlib
import io
import pkgutil

import pytest

import ptlum


def _module_names() -> list[str]:
    names = []
    # The layers live in folders of their own (not under ptlum/): walk each one.
    for package in ["ptlum", *(f"ptlum.{layer}" for layer in ptlum.LAYERS)]:
        names.append(package)
        path = importlib.import_module(package).__path__
        for info in pkgutil.walk_packages(path, package + "."):
            if info.name.rsplit(".", 1)[-1] != "__main__":  # running it starts the CLI
                names.append(info.name)
    return sorted(set(names))


MODULES = _module_names()


def test_every_layer_is_collected():
    for layer in ("plant", "planner", "smc", "fmu", "experiments"):
        assert f"ptlum.{layer}" in MODULES


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name, tmp_path, monkeypatch):
    module = importlib.import_module(name)
    # Examples that write files write them where they say; nothing lands in the clone.
    monkeypatch.chdir(tmp_path)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    report = io.StringIO()
    for test in finder.find(module, name):
        if test.filename is None or not test.examples:
            continue
        runner.run(test, out=report.write)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, report.getvalue()
