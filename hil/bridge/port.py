"""Is ``port = "..."`` a serial device? Asked at load (from the file system only) and again when
the port cannot be configured.

Why: pyserial opens a regular file or ``/dev/null`` and then fails in ``tcsetattr`` with
"Inappropriate ioctl for device", which names neither the problem nor the fix. At load only
what ``stat`` shows is used (``pysim check`` opens no port: opening a bench's USB serial port
resets its Arduino): a path that exists and is not a character device, or a character device
that sysfs files under another class than ``tty`` (``/dev/null`` is ``mem``). A pty (``/dev/pts/N``)
has no sysfs entry and passes; a missing path passes too (the bench may be plugged in later).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

INSTEAD = ("give the bench's serial port (e.g. \"/dev/ttyACM0\" or \"/dev/ttyUSB0\"; list them with "
           "python -m serial.tools.list_ports), the pty path of a virtual bench or emulator you started, or "
           "\"virtual\" / \"emulated\" to start one for the run")


def _device_class(st: os.stat_result) -> str | None:
    """The sysfs class of a character device (``tty``, ``mem``, ...), or None where sysfs does not say."""
    link = Path(f"/sys/dev/char/{os.major(st.st_rdev)}:{os.minor(st.st_rdev)}/subsystem")
    try:
        return Path(os.readlink(link)).name
    except OSError:
        return None


def not_a_serial_device(port: str) -> str | None:
    """Why ``port`` cannot be a serial port, from the file system alone; None if it may be one."""
    try:
        st = os.stat(port)
    except OSError:
        return None
    if stat.S_ISCHR(st.st_mode):
        cls = _device_class(st)
        if cls is None or cls == "tty":
            return None
        what = f"a character device of class '{cls}', not a terminal"
    else:
        what = ("a folder" if stat.S_ISDIR(st.st_mode) else "a regular file" if stat.S_ISREG(st.st_mode)
                else "a named pipe" if stat.S_ISFIFO(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode)
                else "not a character device")
    return f"port = \"{port}\" is not a serial device ({what}); {INSTEAD}"


def why_it_would_not_open(port: str) -> str | None:
    """After pyserial failed to configure ``port``: "not a serial device" if it is no terminal
    (only then is it opened here, once, to ask ``isatty``), else None."""
    found = not_a_serial_device(port)
    if found is not None:
        return found
    try:
        fd = os.open(port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    except OSError:
        return None
    try:
        terminal = os.isatty(fd)
    finally:
        os.close(fd)
    return None if terminal else f"port = \"{port}\" is not a serial device (not a terminal); {INSTEAD}"
