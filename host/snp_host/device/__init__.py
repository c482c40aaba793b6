"""The station's board over a serial port (a real Uno/Nano or the emulator's pty).

    from snp_host.device import Board
    with Board.open("/dev/ttyACM0") as board:      # handshake + schema check
        board.gripper.move_to(40.0, 100.0)         # snp_host.interfaces.Gripper
        board.scale.mass_g(window_s=0.5)           # snp_host.interfaces.Scale
        board.vibrator.vibrate(0.6, 2.0)           # snp_host.interfaces.Vibrator

`DeviceLink` is the protocol engine under them (reliable commands, heartbeats, sample ring,
board-reset detection); errors are DeviceError subclasses from `errors`.
"""

from snp_host.device.board import Board
from snp_host.device.clock import BoardClock
from snp_host.device.config import BoardConfig
from snp_host.device.errors import (
    BoardResetError,
    CommandRejected,
    LinkError,
    OperationStopped,
    OperationTimeout,
    SchemaMismatchError,
)
from snp_host.device.gripper import BoardGripper
from snp_host.device.link import BoardInfo, DeviceLink, LinkEvent, LinkStats
from snp_host.device.ring import SampleRing, SampleWindow, StreamStats
from snp_host.device.scale import BoardScale
from snp_host.device.vibrator import BoardVibrator

__all__ = [
    "Board", "BoardClock", "BoardConfig", "BoardGripper", "BoardInfo", "BoardResetError",
    "BoardScale", "BoardVibrator", "CommandRejected", "DeviceLink", "LinkError", "LinkEvent",
    "LinkStats", "OperationStopped", "OperationTimeout", "SampleRing", "SampleWindow", "SchemaMismatchError",
    "StreamStats",
]
