"""A law that plays a voltage sequence back: the open loop of an optimal-control result."""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError

__all__ = ["OpenLoopLaw"]


class OpenLoopLaw:
    """Applies ``voltages[k]`` at step k, whatever is measured (an open loop).

    The open loop of an optimal-control result
    (:meth:`rrr_analysis.optimal.OCPResult.playback` runs one), or any recorded voltage
    sequence.  A run longer than the sequence holds zero volts after its end.  The
    voltages are applied as given (the engine's amplifier limit +/- ``v_max_V`` still
    applies).  It records nothing.

    Parameters
    ----------
    voltages : array_like
        Motor voltages, shape (n, 3) [V]: row k is held over law period k (copied).

    Attributes
    ----------
    voltages : numpy.ndarray
        The sequence, shape (n, 3) [V], read-only.
    name : str
        The result's ``controller``: ``"OPEN-LOOP"`` unless set (a playback names it
        after the optimal-control problem).
    preview : int
        0: no reference samples ahead are read (nor any reference at all).

    Raises
    ------
    ConfigError
        If ``voltages`` is not an (n, 3) array of finite numbers.

    Examples
    --------
    Replaying a closed loop's voltages on the same (nominal, noise-free) plant retraces
    its motion exactly:

    >>> import numpy as np
    >>> import rrr_analysis as rrr
    >>> closed = rrr.simulate(1, "SYNC2", duration_s=0.5, engine="python")
    >>> law = rrr.OpenLoopLaw(closed.voltage)
    >>> replay = rrr.simulate(1, law, duration_s=0.5)
    >>> replay.controller, law.voltages.shape
    ('OPEN-LOOP', (50, 3))
    >>> float(np.abs(replay.theta - closed.theta).max())  # rad
    0.0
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
        """Prepare a run (nothing to clear: the sequence restarts at step 0).

        Parameters
        ----------
        context : LawContext
            The run (not read).
        """
        self._zero = np.zeros(3)

    def step(self, k, t, reference, measurement):
        """The voltages of step ``k``: ``voltages[k]``, or zeros past the sequence's end.

        Parameters
        ----------
        k : int
            Index of the law period.
        t : float
            Time of the step [s] (not read).
        reference : Reference
            The reference (not read).
        measurement : Measurement
            The measurement (not read).

        Returns
        -------
        voltage : numpy.ndarray
            Shape (3,) [V].
        record : None
            Nothing is recorded.
        """
        return (self.voltages[k] if k < len(self.voltages) else self._zero), None
