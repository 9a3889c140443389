"""njit_cached falls back to an in-memory compile and says so when numba cannot cache."""

import numba

from wave_perception import jit


def test_without_a_cache_location_kernels_still_compile_and_the_flag_says_so(monkeypatch):
    real_njit = numba.njit

    def njit_without_cache_locator(*args, cache=False, **kwargs):
        if cache:  # what numba raises when no cache directory is writable
            raise RuntimeError('cannot cache function: no locator available')
        return real_njit(*args, cache=cache, **kwargs)

    monkeypatch.setattr(jit.nb, 'njit', njit_without_cache_locator)
    monkeypatch.setattr(jit, 'cache_available', True)

    @jit.njit_cached
    def add(a, b):
        return a + b

    assert add(2, 3) == 5
    assert jit.cache_available is False
