"""One way to compile the project's numba kernels (simulator renderer, wave-line fits)."""
from __future__ import annotations

import numba as nb


def njit_cached(fn):
    """njit with an on-disk cache; without a writable cache location, compile in memory."""
    try:
        return nb.njit(cache=True, nogil=True, error_model="numpy")(fn)
    except RuntimeError:      # numba found no writable cache directory (read-only install, no $HOME)
        return nb.njit(cache=False, nogil=True, error_model="numpy")(fn)
