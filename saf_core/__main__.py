"""``python -m saf_core``: the ``saf`` command line (see :mod:`saf_core.cli`)."""
from .cli import main

raise SystemExit(main())
