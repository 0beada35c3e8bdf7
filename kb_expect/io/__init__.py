"""Reading the outside world: world files (:mod:`.world`), event streams (:mod:`.events`)
and the importer of KnowRob semantic maps (:mod:`.semantic_map`). Each checks its input at
the boundary and raises :class:`kb_expect.InputError` naming the field.
"""
