"""The old home of :mod:`vegplan.cli.common` (the helpers every ``vegplan`` command shares),
kept so that ``from vegplan.cli_common import ...`` still works."""

from __future__ import annotations

from .cli.common import *  # noqa: F401,F403
from .cli.common import __all__  # noqa: F401
