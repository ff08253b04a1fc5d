"""``python -m planner``: the command line."""

from .cli import main

raise SystemExit(main())
