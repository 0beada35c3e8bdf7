"""The plug-in contract: :class:`.source.KnowledgeSource`, the base class every knowledge
source derives from (its lifecycle: ``setup``, ``observe``, ``generate``, ``category_of``,
``close``), :class:`.registry.SourceRegistry`, which finds sources through the
``kb_expect.sources`` entry-point group, and :mod:`.commands`, through which a source adds
subcommands to ``kb-expect`` (the ``kb_expect.commands`` group), and :mod:`.jobs`, through
which a source adds kinds of job to the reasoning service (the ``kb_expect.jobs`` group).
"""
