"""``python -m vegplan``: the same as the ``vegplan`` command."""

from vegplan_entry import main

raise SystemExit(main())
