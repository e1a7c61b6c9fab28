"""``python -m empt``: the command line."""
from .cli import main

raise SystemExit(main())
