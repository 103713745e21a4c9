"""Hardware in the loop: the wire protocol to the bench, the host's link, the bridge component that puts
the bench in the plant's place, the virtual bench, the bench's firmware and its emulator (hil/README.md)."""
