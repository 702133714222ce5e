"""``python -m aedmp``: the same command line as the ``aedmp`` script (:mod:`aedmp.cli`)."""

from aedmp.cli import main

raise SystemExit(main())
