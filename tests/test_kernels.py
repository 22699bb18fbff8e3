"""rowlib._kernels.jit_options: the kernels compile where numba has no folder to cache them in."""

import pytest

from rowlib import _kernels

needs_numba = pytest.mark.skipif(not _kernels.HAVE_NUMBA, reason="numba is not installed")


@needs_numba
def test_kernels_are_cached_where_numba_can_and_compiled_per_process_where_it_cannot():
    from numba import njit

    def here():     # a function of a file numba can cache next to (the tests' __pycache__)
        return 1

    namespace = {}
    exec("def nowhere():\n    return 2\n", namespace)     # no source file: no folder to cache it in
    assert _kernels.jit_options(here) == dict(nogil=True, cache=True, boundscheck=False)
    options = _kernels.jit_options(namespace["nowhere"])
    assert options == dict(nogil=True, cache=False, boundscheck=False)
    assert njit(**options)(namespace["nowhere"])() == 2       # njit(cache=True) would raise here
