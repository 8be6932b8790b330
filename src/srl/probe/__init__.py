"""What a representation learned, measured against the simulator's true state (``srl probe``)."""
