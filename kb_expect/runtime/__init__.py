"""Running sources on a world over time: the monitor (:mod:`.monitor`), alerts
(:mod:`.alerts`), the SQLite history (:mod:`.history`), replaying an event stream
(:mod:`.replay`), plots (:mod:`.plots`) and terminal progress (:mod:`.progress`).
"""
