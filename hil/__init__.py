"""Hardware in the loop: the wire protocol to the bench, the virtual bench and (later) the bridge component."""
