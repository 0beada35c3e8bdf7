"""The ``kb-expect`` command line (:mod:`.main`)."""
