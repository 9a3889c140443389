"""One way to compile the project's numba kernels (simulator renderer, wave-line detector)."""

from __future__ import annotations

import numba as nb

# False once a kernel had to be compiled without numba's on-disk cache (no writable location):
# every process then compiles it again (set NUMBA_CACHE_DIR to a writable folder)
cache_available = True


def njit_cached(fn):
    """njit with an on-disk cache; without a writable cache location, compile in memory."""
    global cache_available
    try:
        return nb.njit(cache=True, nogil=True, error_model='numpy')(fn)
    except RuntimeError:  # numba found no writable cache directory (read-only install, no $HOME)
        cache_available = False
        return nb.njit(cache=False, nogil=True, error_model='numpy')(fn)
