"""The normality tree: categories (a Composite of any depth), the combiners that turn
children into one normality (:mod:`.combiners`), the immutable result nodes (:mod:`.nodes`),
the dynamic pool of expectations (:mod:`.pool`), other groupings of the same leaves
(:mod:`.views`) and rendering (:mod:`.display`).

The tree knows nothing of the scene or of physics.
"""
