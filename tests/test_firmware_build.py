"""The bench firmware builds with Debian's gcc-avr, avr-libc and arduino-core-avr into an ELF and a
HEX that fit the ATmega2560, and the ELF holds what the firmware must have: the encoder's INT4/INT5
and Timer1 interrupt vectors, both UARTs. Without the toolchain: a failure under CI=true (setup.sh
installs it there), a skip naming the install command otherwise."""

from __future__ import annotations

import os
import subprocess

import pytest

from hil.firmware.build import APT_PACKAGES, FLASH_BYTES, RAM_BYTES, build_firmware, missing_tools

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def image(tmp_path_factory):
    problems = missing_tools()
    if problems:
        msg = f"AVR toolchain missing ({'; '.join(problems)}): apt-get install -y {APT_PACKAGES}"
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    return build_firmware(tmp_path_factory.mktemp("firmware"))


def test_firmware_fits_the_atmega2560(image):
    assert image.elf.is_file() and image.hex.is_file()
    assert 0 < image.flash < FLASH_BYTES and 0 < image.ram < RAM_BYTES
    # the HEX holds the flash image: its data records add up to .text + .data
    data = sum(int(line[1:3], 16) for line in image.hex.read_text().splitlines() if line[7:9] == "00")
    assert data == image.flash
    print(image.report())


def test_firmware_has_its_interrupts_and_uarts(image):
    symbols = subprocess.run(["avr-nm", "-C", str(image.elf)], capture_output=True, text=True, check=True).stdout
    for name in ("__vector_5", "__vector_6",  # INT4, INT5: encoder A and B (D2, D3)
                 "__vector_17", "__vector_18",  # TIMER1_COMPA: the tick and its sample; COMPB: the bus timeout
                 "__vector_25", "__vector_26",  # USART0_RX, USART0_UDRE: the host link's own driver
                 "__vector_36", "__vector_37", "__vector_38",  # USART1_RX, _UDRE, _TX (bus turnaround)
                 "hp_decoder_feed", "dev_check_watchdog", "dxl_parser_feed"):
        assert f" {name}" in symbols, f"{name} missing from the firmware ELF"
    # the core's HardwareSerial is not linked: its per-byte cost was more than the wire's byte time
    assert " Serial" not in symbols and " Serial1" not in symbols


def test_rebuild_is_incremental(image, tmp_path):
    again = build_firmware(image.elf.parent)
    assert (again.flash, again.ram) == (image.flash, image.ram)
