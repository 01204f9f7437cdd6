"""``python -m vegplan.cli``: the same as the ``vegplan`` command."""

from vegplan.cli import main

raise SystemExit(main())
