"""The plug-in contract: :class:`.source.KnowledgeSource`, the base class every knowledge
source derives from, and :class:`.registry.SourceRegistry`, which finds sources through the
``kb_expect.sources`` entry-point group.
"""
