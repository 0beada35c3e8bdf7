"""Running sources on a world over time.

:class:`.session.Session` is the one public entry: a world (a file, a bundled name or a
dict), its sources, events in, snapshots and the check report out; every command of the CLI
runs on it. Beneath it: the monitor (:mod:`.monitor`, which feeds events to the scene, asks
sources to regenerate and validates the pool), alerts (:mod:`.alerts`), the violation record
shared by the monitor and the store (:mod:`.stored`), the SQLite history (:mod:`.history`),
replaying an event stream (:mod:`.replay`), plots (:mod:`.plots`) and terminal progress
(:mod:`.progress`).
"""
