"""The built-in knowledge sources, installed as ``kb_expect.sources``.

Each source is a sub-package registered in the entry-point group ``kb_expect.sources`` of
``pyproject.toml``, the same way a third-party source is. See ``README.md`` in this folder.
"""
