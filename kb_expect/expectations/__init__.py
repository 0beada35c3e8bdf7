"""Expectations: explicit knowledge of how the world normally is.

:mod:`.expectation` holds the base class (the framework owns ``validate``; a type implements
``measure``), :mod:`.status` the result of one validation, :mod:`.hooks` when an expectation
is validated, and one module per type: :mod:`.logical`, :mod:`.temporal`,
:mod:`.probabilistic` and :mod:`.observed` (a fact about the scene, read at validation time).
"""
