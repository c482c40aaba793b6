"""One board, all of it: the link and the three backends over it."""

from __future__ import annotations

import snp_protocol as sp

from snp_host.device.config import BoardConfig
from snp_host.device.errors import CommandRejected
from snp_host.device.gripper import BoardGripper
from snp_host.device.link import BoardInfo, DeviceLink, LinkEvent
from snp_host.device.scale import BoardScale
from snp_host.device.vibrator import BoardVibrator
from snp_host.interfaces import DeviceError


class Board:
    """`with Board.open("/dev/ttyACM0") as b: b.gripper.move_to(40, 100)`."""

    def __init__(self, link: DeviceLink, rate_sps: int = 80) -> None:
        self.link = link
        self.config = BoardConfig(link)
        self.gripper = BoardGripper(link)
        self.scale = BoardScale(link, rate_sps=rate_sps)
        self.vibrator = BoardVibrator(link, faults=self.latched_faults)
        self.cleared_on_open: list[str] = []  # faults a bring-up session cleared at start
        self._incidents: list[str] = []
        link.add_listener(self._on_link_event)

    def _on_link_event(self, ev: LinkEvent) -> None:
        if ev.kind == "reset":
            flags = ev.detail.get("reset_flags") or []
            self._incidents.append(f"reset ({', '.join(flags) or ev.detail.get('why', 'cause unknown')})")
        elif ev.kind == "fault" and ev.detail.get("latched"):
            self._incidents.append(f"latched {ev.detail.get('code')} (safe state)")

    def incidents(self) -> list[str]:
        """What interrupted the board since this host connected, oldest first: every reset
        ("reset (EXTERNAL)") and latched fault ("latched HX711_UNPLUGGED (safe state)"). A
        caller compares lengths to tell whether the board was interrupted meanwhile."""
        return list(self._incidents)

    @property
    def info(self) -> BoardInfo:
        """The latest identify reply (renewed by every re-handshake after a reset)."""
        assert self.link.info is not None
        return self.link.info

    @classmethod
    def open(cls, port: str, baud: int = 115200, rate_sps: int = 80, **link_kw: float) -> Board:
        link = DeviceLink(port, baud, **link_kw)  # type: ignore[arg-type]
        link.open()
        try:
            return cls(link, rate_sps=rate_sps)
        except BaseException:
            link.close()
            raise

    def faults(self) -> list[str]:
        """Faults active on the board now (latched ones stay until `clear_faults`)."""
        return _fault_names(self.gripper.state())

    def latched_faults(self) -> list[str]:
        """The faults holding the board in its safe state (FAULTED: nothing moves until
        `clear_faults`); [] when it is not in it."""
        st = self.gripper.state()
        return _fault_names(st) if st.state == sp.GripperState.FAULTED else []

    def clear_faults(self, names: list[str] | None = None) -> None:
        """Clear latched faults (all when `names` is None); the board refuses (FAULTED) while
        a cause persists, e.g. the HX711 is still unplugged."""
        mask = sp.Faults(0)
        for f in sp.Faults:
            if names is None or f.name in names:
                mask |= f
        if names is not None:
            unknown = set(names) - {f.name for f in sp.Faults}
            if unknown:
                raise ValueError(f"unknown faults {sorted(unknown)}")
        try:
            self.link.command(sp.ClearFault(mask=mask))
        except CommandRejected as exc:
            raise DeviceError(f"board kept its faults ({exc.code}): "
                              f"{', '.join(self.faults())}") from exc

    def close(self) -> None:
        self.link.close()

    def __enter__(self) -> Board:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _fault_names(state: sp.Message) -> list[str]:
    """The fault bits set in a state reply, by name."""
    return [f.name for f in type(state.faults) if f & state.faults]
