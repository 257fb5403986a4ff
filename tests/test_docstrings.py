"""The examples in the docstrings run (every module of the three packages)."""
import doctest
import importlib
import pkgutil

import pytest

import measurements
import models
import od


def _modules():
    out = []
    for pkg in (models, measurements, od):
        out.append(pkg.__name__)
        for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
            if not info.name.endswith("__main__"):
                out.append(info.name)
    return out


@pytest.mark.parametrize("name", _modules())
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} examples failed"
