"""The long-running service: the daemon's life cycle, systemd notification, exit codes."""
