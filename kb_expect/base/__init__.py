"""The ground floor: the bounds on input (:mod:`.limits`), the checks that clean input at
the boundary (:mod:`.checks`, :mod:`.files`), the numeric tolerances (:mod:`.tolerances`),
fast frozen records (:mod:`.records`) and optional dependencies (:mod:`.extras`).

Every other layer may import from here; nothing here imports another layer except
:mod:`kb_expect.errors`.
"""
