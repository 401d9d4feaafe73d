"""A law that plays a voltage sequence back: the open loop of an optimal-control result."""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError

__all__ = ["OpenLoopLaw"]


class OpenLoopLaw:
    """Applies ``voltages[k]`` (V, shape (n, 3)) at step k, whatever is measured.

    A run longer than the sequence holds zero volts after its end.  The voltages are
    applied as given (the engine's amplifier limit still applies).

    Raises
    ------
    ConfigError
        If ``voltages`` is not an (n, 3) array of finite numbers.
    """

    preview = 0

    def __init__(self, voltages):
        v = np.asarray(voltages, dtype=float)
        if v.ndim != 2 or v.shape[1] != 3 or not np.all(np.isfinite(v)):
            raise ConfigError(f"voltages: expected an (n, 3) array of finite numbers, got "
                              f"shape {v.shape}")
        self.voltages = v.copy()
        self.voltages.setflags(write=False)
        self.name = "OPEN-LOOP"

    def reset(self, context):
        self._zero = np.zeros(3)

    def step(self, k, t, reference, measurement):
        return (self.voltages[k] if k < len(self.voltages) else self._zero), None
