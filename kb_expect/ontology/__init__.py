"""The household class hierarchy (loaded from the Turtle file shipped as
``kb_expect.ontology_files``) and its mapping to KnowRob/SOMA classes: :mod:`.hierarchy`.
"""
