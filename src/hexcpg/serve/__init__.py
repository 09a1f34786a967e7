"""hexcpg serve: the live browser dashboard (see :mod:`hexcpg.serve.server`)."""

SERVE_DURATION_S = 600.0  # a dashboard walk lasts up to 10 min unless --duration says otherwise
DEFAULT_HTTP_PORT = 8765
