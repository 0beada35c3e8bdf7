"""The shared scene graph that knowledge sources read: the graph itself (:mod:`.graph`),
poses and frames (:mod:`.transforms`), collision shapes (:mod:`.shapes`) and the providers of
derived relations (:mod:`.relations`).
"""
