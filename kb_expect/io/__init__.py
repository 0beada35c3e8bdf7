"""Reading the outside world: world files (:mod:`.world`), event streams (:mod:`.events`),
the importer of KnowRob semantic maps (:mod:`.semantic_map`), and ROS bags as event streams
(:mod:`.bag`, with the topic map :mod:`.topics` and the decoding of the map's message types
from their bytes, :mod:`.wire`). Each checks its input at the boundary and raises
:class:`kb_expect.InputError` (a bag's problems :class:`kb_expect.errors.BagError`) naming
the field.
"""
