"""The bench firmware (C/C++ for the Arduino core) and its build: ``python -m hil.firmware.build``."""
