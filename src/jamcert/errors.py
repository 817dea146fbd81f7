"""Every exception and warning jamcert raises on purpose.

Numerical kernels never raise; they return flags that the thin Python wrappers
turn into these exceptions, naming the function, the field and the value.
Imports nothing from jamcert (every layer may import it).
"""


class JamcertError(Exception):
    """Base class of every error jamcert raises on purpose."""


class InvalidPackingError(JamcertError, ValueError):
    """A packing (or a file holding one) is malformed: the message names the field."""


class MissingExtraError(JamcertError, ImportError):
    """A file format needs an optional dependency that is not installed; the message is
    one line naming the ``pip install 'jamcert[extra]'`` to run."""


class OverlapError(InvalidPackingError):
    """Particles overlap (ζ < −tol); ``pairs`` lists ``(i, j, image, zeta)``."""

    def __init__(self, message, pairs=()):
        super().__init__(message)
        self.pairs = list(pairs)


class SolverError(JamcertError, RuntimeError):
    """A solver backend failed in a way that leaves no usable answer."""


class SnapError(JamcertError, RuntimeError):
    """The jamming point of the contact network could not be found near the packing
    (:func:`jamcert.snap_to_contact`).  A numerical outcome about a valid packing, not an
    input error: ``certify --snap`` then certifies the packing as given and says why."""


class NotNearJammingError(SnapError):
    """The LP chain measured a climb: the packing densifies along a collective mode, so it
    is not near a jamming point.  :func:`jamcert.snap_to_contact` (``"auto"``) then tries no
    further method, because each would climb the same way (docs/snap.md)."""


class EnclosureError(JamcertError, RuntimeError):
    """The rigorous derivative enclosure failed for some contact (the message names it)."""


class InaccurateSolveWarning(RuntimeWarning):
    """A solve ended without a verified answer (status ``inaccurate``/``error``)."""


class InputWarning(UserWarning):
    """The input was accepted with a change the user should know of (e.g. duplicate
    contacts merged); the message names the field and the entries."""


class ResumeMismatchError(JamcertError, ValueError):
    """A checkpoint was written by a run with other parameters than the one asked to resume
    it; ``differences`` lists ``(name, in_checkpoint, requested)``."""

    def __init__(self, message, differences=()):
        super().__init__(message)
        self.differences = list(differences)


class GenerationInterrupted(JamcertError):
    """``generate_packing`` stopped on request (SIGINT/SIGTERM) between two cycles.

    ``checkpoint`` is the file holding the last completed cycle (None without one),
    ``signum`` the signal, ``cycle`` and ``collisions`` the counters of that state and
    ``parameters`` the run's parameters (what a resume must repeat)."""

    def __init__(self, message, *, checkpoint=None, signum=None, cycle=0, collisions=0,
                 parameters=None):
        super().__init__(message)
        self.checkpoint = checkpoint
        self.signum = signum
        self.cycle = cycle
        self.collisions = collisions
        self.parameters = dict(parameters or {})
