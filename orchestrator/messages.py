"""Collect what FMUs log through the FMI logger callback, to report it in one line."""
from __future__ import annotations

import re

__all__ = ["MessageLog"]

_STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}
# pythonfmu wraps a Python exception as "Fatal py exception encountered: [call] ...\nValueError('text')"
_PY_EXCEPTION = re.compile(r"^\w+(?:Error|Exception)\((['\"])(.*)\1\)$", re.S)


class MessageLog:
    """An FMI 2.0 logger callback (pass the instance as fmpy's ``logger``) that keeps the messages."""

    def __init__(self):
        self.messages: list[tuple[str, str, str]] = []  # (instance, status, text)

    def __call__(self, component_environment, instance_name, status, category, message):
        text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        name = instance_name.decode("utf-8", "replace") if isinstance(instance_name, bytes) else str(instance_name)
        self.messages.append((name, _STATUS.get(int(status), str(status)), text))

    def last_problem(self) -> str | None:
        """The text of the last error or fatal message, without pythonfmu's wrapping."""
        for _, status, text in reversed(self.messages):
            if status in ("error", "fatal"):
                last = text.strip().splitlines()[-1].strip()
                match = _PY_EXCEPTION.match(last)
                return match.group(2) if match else last
        return None
