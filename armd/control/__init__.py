"""Control: the controller's thread-safe front, the control loop (the one state machine), faults, requests."""
