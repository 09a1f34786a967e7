"""The servo bus edge: AX-12A control table and units, Protocol 1.0 packets, emulator."""
