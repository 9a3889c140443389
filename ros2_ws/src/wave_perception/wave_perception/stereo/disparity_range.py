"""The disparity search range a rig needs, from the sea plane it sees.

The nearest water, at the bottom of the image, has the largest disparity: f B / Z of the ray
through the bottom row, which depends on the rig's baseline, its height above the water and its
pitch. None of these is typed in: the sea plane's disparity is affine in the pixel, so a robust
affine fit of the pixels matched within the present range (the far water always is) extrapolates
to the bottom corners, and the range is that disparity times ``margin``, rounded up to a multiple
of 16 within [min_range, max_range] (a crest nearer than the mean plane in the bottom rows, a metre
from the bow, is left unmatched: it is hitting already). The range changes only when the median of
the last ``frames`` estimates (one every ``every`` frames, every ``settled_every`` once it has held
for 4 x ``frames`` estimates) leaves [``shrink_below`` x range, ``grow_above`` x range]. It starts
at max_range, where the whole plane is matched: a fit of the plane a short range clips reads the
range itself (through the graph, a 1.1 m rig at 64 px read 62 where it needs 111), so it cannot
tell how short it is; a range found too small later opens to max_range again, then shrinks.
At 640x360 and 72 deg: a 12 cm rig 0.5 m up needs 64 px, 0.3 m up 96, a 1.1 m rig 2 m up 144.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from wave_perception.geometry.sea_plane import fit_sea_plane_disparity


class DisparityRangeAdvisor:
    """Proposes a new disparity_range (px, a multiple of ``multiple``) from frames of disparity."""

    def __init__(
        self,
        min_range: int = 32,
        max_range: int = 256,
        margin: float = 1.0,
        frames: int = 5,
        every: int = 2,
        settled_every: int = 20,
        shrink_below: float = 0.6,
        grow_above: float = 1.1,
        multiple: int = 16,
    ) -> None:
        if not (0 < min_range <= max_range and margin >= 1.0 and frames >= 1 and 0 < shrink_below < 1):
            raise ValueError(
                f'disparity range advisor: need 0 < min_range <= max_range, margin >= 1, frames >= 1 and '
                f'0 < shrink_below < 1, got {min_range}, {max_range}, {margin}, {frames}, {shrink_below}'
            )
        self.current = int(max_range)
        self.min_range, self.max_range, self.multiple = int(min_range), int(max_range), int(multiple)
        self.margin, self.shrink_below, self.grow_above = float(margin), float(shrink_below), float(grow_above)
        self._needs: deque[float] = deque(maxlen=int(frames))
        self.every, self.settled_every = max(1, int(every)), max(1, int(every), int(settled_every))
        self._seen = 0
        self._estimates = 0  # since the last change

    def need(self, disparity: np.ndarray) -> float:
        """px, the largest disparity of the sea plane in this frame (at the bottom corners), NaN if
        the frame shows too little matched water."""
        h, w = disparity.shape
        coef = fit_sea_plane_disparity(disparity, max_disparity_px=0.95 * self.current)
        if coef is None:
            return math.nan
        a, b, c = coef
        if b <= 0:  # disparity must grow towards the bottom of the image (nearer water)
            return math.nan
        return max(a * u + b * (h - 1) + c for u in (0.0, w - 1.0))

    def update(self, disparity: np.ndarray) -> int | None:
        """The new range if this frame makes it change, else None."""
        self._seen += 1
        settled = self._estimates >= 4 * self._needs.maxlen  # no change for a while: look less often
        if (self._seen - 1) % (self.settled_every if settled else self.every):
            return None
        self._estimates += 1
        n = self.need(disparity)
        if math.isfinite(n):
            self._needs.append(n)
        if len(self._needs) < self._needs.maxlen:
            return None
        want = self.margin * float(np.median(self._needs))
        proposed = int(math.ceil(want / self.multiple) * self.multiple)
        proposed = min(max(proposed, self.min_range), self.max_range)
        if want > self.grow_above * self.current:
            # the fit saw only the water the present range matched: measure again with the whole
            # range, then shrink to what the sea plane needs
            proposed = self.max_range
        elif proposed >= self.shrink_below * self.current or proposed >= self.current:
            return None
        if proposed == self.current:
            return None
        self.current = proposed
        self._needs.clear()
        self._estimates = 0
        return proposed
