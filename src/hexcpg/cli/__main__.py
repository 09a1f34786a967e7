"""``python -m hexcpg.cli ...``: the ``hexcpg`` command."""

from . import main

raise SystemExit(main())
