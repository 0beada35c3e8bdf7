"""``python -m kb_expect`` is the ``kb-expect`` command."""

from .cli import main

raise SystemExit(main())
