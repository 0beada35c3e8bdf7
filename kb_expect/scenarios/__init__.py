"""The paper's scenarios as demos (``kb-expect demo kitchen|patrol|morning``).

Each scenario is simulated (:mod:`kb_expect.sim`), its recording is written as SPEC world and
event files and replayed through the monitor exactly as ``kb-expect replay`` replays them, and
the run is written out as SPEC §5 lists: lines, CSV, a figure shaped like the paper's, camera
frames and a summary. Scenarios are found through the ``kb_expect.scenarios`` entry-point
group, like sources, so a source's package can contribute one (the morning routine lives with
the ``human_activity`` source).
"""
