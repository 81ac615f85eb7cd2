"""What several tests of the ground tools share."""

from __future__ import annotations

import signal


def default_sigint() -> None:
    """A ``preexec_fn`` for a command a test interrupts: SIGINT back to its default in the child
    before exec (a suite started in the background of a shell without job control inherits it
    ignored, and so would the command)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
