"""Typed failures of the board link; all are DeviceError (an OSError), so the CLI prints them
as one clean line."""

from __future__ import annotations

from snp_host.interfaces import DeviceError


class LinkError(DeviceError):
    """The serial link failed: port missing, board silent, retransmissions exhausted."""


class SchemaMismatchError(DeviceError):
    """The board speaks another protocol version or schema than this host."""


class BoardResetError(DeviceError):
    """The board reset while an operation was in flight; the operation was not retried."""


class CommandRejected(DeviceError):
    """The board NAKed a command (out of range, busy, faulted...); nothing was executed."""

    def __init__(self, command: str, code: str, detail: str = "") -> None:
        super().__init__(f"board rejected {command}: {code}{': ' + detail if detail else ''}")
        self.command = command
        self.code = code


class OperationStopped(DeviceError):
    """The board ended an operation before it completed: a stop, the safe state of a fault,
    or a newer request of the same kind."""


class OperationTimeout(DeviceError):
    """A started operation did not complete within its board-time budget."""
