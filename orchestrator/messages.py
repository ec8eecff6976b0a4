"""Collect what FMUs log through the FMI logger callback, to report it in one line."""
from __future__ import annotations

import collections
import re

__all__ = ["MessageLog", "STATUS_NAMES"]

STATUS_NAMES = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}
"""fmi2Status (and fmi3Status, without pending) by number."""
# pythonfmu wraps a Python exception as "Fatal py exception encountered: [call] ...\nValueError('text')"
_PY_EXCEPTION = re.compile(r"^\w+(?:Error|Exception)\((['\"])(.*)\1\)$", re.S)


class MessageLog:
    """An FMI logger callback (pass the instance as fmpy's ``logger``) that keeps the last messages.

    Only the newest ``keep`` messages are kept, so that a chatty FMU cannot fill the memory
    over a long run.
    """

    def __init__(self, keep: int = 500):
        self.messages: collections.deque[tuple[str, str, str]] = collections.deque(maxlen=keep)  # (instance, status, text)

    def __call__(self, component_environment, instance_name, status, category, message):
        # the message is a printf format whose arguments a Python callback cannot see; FMUs that pass their text
        # as the format double its '%' signs
        text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        text = text.replace("%%", "%")
        name = instance_name.decode("utf-8", "replace") if isinstance(instance_name, bytes) else str(instance_name)
        self.messages.append((name, STATUS_NAMES.get(int(status), str(status)), text))

    def fmi3_logger(self, instance_name: str):
        """The callback for FMI 3.0's ``logMessage``, which passes no instance name: its messages are kept as
        those of ``instance_name``."""
        name = instance_name.encode("utf-8")
        return lambda environment, status, category, message: self(environment, name, status, category, message)

    def of_status(self, status: str) -> list[tuple[str, str]]:
        """(instance, text) of every message logged with ``status`` ("warning", "error", ...)."""
        return [(name, text.strip()) for name, s, text in self.messages if s == status]

    def last_problem(self) -> str | None:
        """The text of the last discard, error or fatal message (a call refused says why with its own status),
        without pythonfmu's wrapping."""
        for _, status, text in reversed(self.messages):
            if status in ("discard", "error", "fatal"):
                last = text.strip().splitlines()[-1].strip()
                match = _PY_EXCEPTION.match(last)
                return match.group(2) if match else last
        return None
