"""The simulation harness of the scenario demos (``kb-expect demo``), in PyBullet.

A scenario is simulated headless (PyBullet ``DIRECT``): the world's bodies, a mobile robot that
collides physically with furniture and follows a planned path, a detection sensor that reports
only what is in its field of view and line of sight, and scripted people. What the robot
perceived is kept as a :class:`~kb_expect.sim.recording.Recording`: SPEC §2 world data and
SPEC §3 events. The monitor is never called from inside the simulation; the recording is
replayed through it afterwards, exactly as ``kb-expect replay`` would.

PyBullet is imported lazily, inside the functions that need it (the ``projection`` extra), so
importing this package costs nothing.
"""
