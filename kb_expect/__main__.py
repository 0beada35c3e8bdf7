"""``python -m kb_expect`` is the ``kb-expect`` command."""

from kb_expect.cli.main import main

raise SystemExit(main())
