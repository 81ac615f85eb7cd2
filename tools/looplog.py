"""The one reader of the vehicle's loop record: the ``fcu_loop`` topic of a ULog file.

The vehicle writes that topic (:data:`fcu.ulog.FCU_LOOP`) into the ring it serves as
log 0 and into its flight logs; ``stepcmd`` reads a downloaded ring
(:mod:`tools.logfetch`) and ``fcu-logplot`` a file (:mod:`tools.logplot`) through
:func:`read_loop_topic`, with pyulog (the field's ULog reader).
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

#: The loop record's topic.
TOPIC = "fcu_loop"


class LoopLogError(Exception):
    """The bytes are not a readable ULog file."""


class NoLoopTopic(LoopLogError):
    """A readable ULog file without the ``fcu_loop`` topic (another autopilot's log)."""


@dataclass(frozen=True)
class LoopTopic:
    """The loop record of a ULog file.

    Attributes
    ----------
    data : dict of str to numpy array
        The topic's fields by pyulog's names (``timestamp`` in µs, ``u[0]`` ... ``u[3]``).
    messages : list of (float, str)
        The log's logged strings: (log time in s, text), oldest first.
    """

    data: dict[str, np.ndarray]
    messages: list[tuple[float, str]]


def read_loop_topic(source: bytes | Path) -> LoopTopic:
    """The ``fcu_loop`` topic and the messages of the ULog file ``source`` (its bytes or path).

    Raises
    ------
    NoLoopTopic
        A ULog file without that topic (the message names the topics it has).
    LoopLogError
        Not a ULog file, or one pyulog cannot read.
    OSError
        A path that cannot be read.
    """
    from pyulog import ULog

    if isinstance(source, Path):
        with source.open("rb") as f:
            head = f.read(4)
        stream: io.BytesIO | str = str(source)
    else:
        head, stream = source[:4], io.BytesIO(source)
    if head != b"ULog":
        raise LoopLogError("not a ULog file")
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # pyulog prints what it finds damaged
            log = ULog(stream, [TOPIC])
    except OSError:
        raise
    except Exception as exc:  # pyulog raises a variety of types on a damaged file
        raise LoopLogError(f"not a readable ULog file ({exc})") from exc
    found = [d for d in log.data_list if d.name == TOPIC]
    if not found:
        names = ", ".join(sorted({d.name for d in log.data_list})) or "none"
        raise NoLoopTopic(f"no {TOPIC} data in this ULog file (its topics: {names})")
    return LoopTopic(found[0].data, [(m.timestamp / 1e6, str(m.message)) for m in log.logged_messages])
