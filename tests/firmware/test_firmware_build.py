"""`snp firmware build` builds real AVR images and reports their size."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest
from snp_host.cli.cmd_firmware_build import REPO_ROOT, FirmwareBuildError, build_firmware
from snp_host.cli.main import main

EM_AVR = 83


def _elf_machine(path: Path) -> int:
    head = path.read_bytes()[:20]
    assert head[:4] == b"\x7fELF"
    return struct.unpack_from("<H", head, 18)[0]


def test_build_prints_the_uno_elf_path_last_and_sizes(capsys: pytest.CaptureFixture[str]) -> None:
    # One test, so parallel workers never run two makes on the same tree.
    assert main(["firmware", "build"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    elf = Path(last)
    assert elf == REPO_ROOT / "build" / "firmware" / "uno" / "firmware.elf"
    assert _elf_machine(elf) == EM_AVR
    results = build_firmware()  # up to date now: parses the size report
    uno, mega = results["uno"], results["mega"]
    assert uno.elf == elf
    assert uno.hex is not None and uno.hex.read_text().startswith(":")
    assert _elf_machine(mega.elf) == EM_AVR
    assert 0 < uno.ram_bytes <= 640  # the static RAM budget on the ATmega328P
    assert 0 < uno.flash_bytes <= 8192  # the flash budget (the build fails above it)


def test_missing_makefile_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(FirmwareBuildError, match="firmware.mk"):
        build_firmware(repo=tmp_path)
