"""The virtual bench's settings, each with its documented default (docs/hil-protocol.md, "Virtual bench").

Why these defaults: they make the virtual bench the co-simulated bench chain (bench_servo) plus
only what a bench adds by construction (quantization, the servo's 0.5 ms inner loop, a device
clock), so a difference between the two runs can be attributed; friction, noise and dead time
are there to be turned on (measured SUGAR values are not known to this project).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hil.protocol import ENCODER_CPR_DEFAULT, PROTOCOL_VERSION


@dataclass
class Faults:
    """Fault injection. Times are seconds after the first ARM (the moment a run starts)."""

    drop: float = 0.0  # fraction of device -> host frames not sent
    corrupt: float = 0.0  # fraction of device -> host frames with one byte replaced by a random other
    latency: float = 0.0  # s added to every device -> host frame
    jitter: float = 0.0  # s, plus a uniform 0..jitter (frames stay in order, as on a serial line)
    stall_after: float | None = None  # the device stops sending (it keeps running: its watchdog trips)
    disconnect_after: float | None = None  # the link is gone: the pty closes and the bench exits
    reboot_after: float | None = None  # the device restarts: torque off, tick 0, a new INFO (new boot_id)
    bad_servo_after: float | None = None  # the servo answers positions outside 0..1023 from then on
    version: int = PROTOCOL_VERSION  # the protocol version the device speaks (a mismatch test)


@dataclass
class BenchConfig:
    period: float = 0.002  # the device tick [s] (500 Hz, SUGAR)
    inner_step: float = 0.0005  # servo + plant step inside a tick [s]
    spin: float = 0.0005  # pacing: sleep until this long before the deadline, then spin
    baud: int = 0  # > 0: emulate the UART's wire time (10 bits/byte) both ways; 0: the pty's own speed
    encoder_cpr: int = ENCODER_CPR_DEFAULT  # counts per revolution (a 1024-line quadrature encoder x4)
    encoder_offset: int = 0  # raw count at q_u = 0 (the device was powered on hanging at rest)
    encoder_noise: float = 0.0  # std of the bar-angle noise before quantization [counts]
    servo_noise: float = 0.0  # std of the hip-angle noise before quantization [servo counts]
    servo_dead_time: float = 0.0  # delay from goal to the servo's PID [s] (rounded to inner steps)
    pivot_viscous: float = 0.0  # Acrobot b_u [N m s/rad]
    pivot_coulomb: float = 0.0  # Acrobot c_u [N m]
    start: dict[str, float] = field(default_factory=dict)  # Acrobot start values: q_u, q_a, dq_u, dq_a
    hold_until_arm: bool = True  # the plant is held at its start state until the first ARM
    watchdog_ticks: int = 5  # no valid command for this many periods while armed -> SAFE
    torque_off_delay: float = 1.0  # in SAFE, no host frame for this long -> TORQUE_OFF [s]
    duration: float | None = None  # exit after this long [s]; None: until SIGTERM/SIGINT
    seed: int = 0  # noise and fault randomness
    realtime_priority: int = 10  # SCHED_FIFO priority of the bench process if permitted; 0: off
    faults: Faults = field(default_factory=Faults)
