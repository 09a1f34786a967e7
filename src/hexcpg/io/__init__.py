"""The backend interface, the one loop, observers (telemetry, metrics) and the ideal and dry-run backends."""
