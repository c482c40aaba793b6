"""Typed access to the board's persistent configuration (RAM copy; `save` writes EEPROM)."""

from __future__ import annotations

import snp_protocol as sp

from snp_host.device.link import DeviceLink


def _key(key: str | int) -> sp.ConfigKey:
    try:
        return sp.ConfigKey[key] if isinstance(key, str) else sp.ConfigKey(key)
    except (KeyError, ValueError) as exc:
        raise ValueError(f"unknown config key {key!r}; known: "
                         f"{', '.join(k.name for k in sp.ConfigKey)}") from exc


class BoardConfig:
    def __init__(self, link: DeviceLink) -> None:
        self.link = link

    def get(self, key: str | int) -> float:
        return float(self.link.command(sp.ConfigGet(key=_key(key))).value)

    def set(self, key: str | int, value: float) -> float:
        """Set the RAM value (range-checked by the codec and the board); returns what is stored."""
        return float(self.link.command(sp.ConfigSet(key=_key(key), value=value)).value)

    def save(self, board_timeout_s: float = 2.0) -> None:
        """Persist the RAM config; returns once the board reports the image in EEPROM
        (config_saved: at most ~0.3 s of board time for the 74-byte image)."""
        w = self.link.expect(lambda m: m.NAME == "config_saved", "config_save")
        try:
            self.link.command(sp.ConfigSave())
        except BaseException:
            self.link.cancel(w)
            raise
        self.link.wait(w, board_timeout_s)

    def reset_defaults(self) -> None:
        self.link.command(sp.ConfigReset())

    def all(self) -> dict[str, float]:
        return {k.name: self.get(k) for k in sp.ConfigKey}
