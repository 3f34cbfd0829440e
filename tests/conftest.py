"""Fixtures shared by the model's test modules."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from plazer import model


@pytest.fixture(scope="module", params=["compiled", "numpy"])
def fast_path(request: pytest.FixtureRequest) -> Iterator[str]:
    """Run a module's tests over both implementations of the model's fast path: the compiled inner loops
    (``plazer._kernels``) and the NumPy arithmetic used where they are not built.  Module-scoped, so
    hypothesis's tests may use it."""
    built = model._kernels
    if request.param == "compiled" and built is None:
        pytest.fail("plazer._kernels is not built: reinstall with a C compiler (pip install -e .)")
    model._kernels = built if request.param == "compiled" else None
    try:
        yield request.param
    finally:
        model._kernels = built
