"""Every docstring example runs: doctest.testmod on each module of etpc, etpc.io, etpc.design
and etpc.testbed (found with pkgutil, so a new module is covered without editing this list)."""

import doctest
import importlib
import pkgutil

import pytest

PACKAGES = ("etpc", "etpc.io", "etpc.design", "etpc.testbed")


def _modules():
    names = []
    for package in PACKAGES:
        names.append(package)
        pkg = importlib.import_module(package)
        for info in pkgutil.iter_modules(pkg.__path__, package + "."):
            if info.name not in PACKAGES and info.name != "etpc.__main__":
                names.append(info.name)
    return sorted(set(names))


MODULES = _modules()


def test_every_package_is_walked():
    assert {"etpc.checks", "etpc.io.recording", "etpc.design.ccl", "etpc.testbed.model"} \
        <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_doctests(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed"
