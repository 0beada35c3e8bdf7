"""The ``kb-expect`` command line: :mod:`.main` (the parser and how a command ends),
:mod:`.commands` and :mod:`.replay` (the built-in commands, each over a
:class:`~kb_expect.runtime.session.Session`), :mod:`.options` (the arguments they share),
:mod:`.parser` (one-line usage errors) and :mod:`.signals` (interruptions). Plug-ins add
commands through :mod:`kb_expect.plugins.commands`."""
