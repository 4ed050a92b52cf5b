"""Execution: the executive that picks, watches, replans and carries; the execution monitor (eq. 2 every
control step, the rules asked whether to replan); and the disturbances that test them.

It talks to the knowledge base through :class:`~affordkb.execution.knowledge.SceneKB`, to the arm through
the public methods of :class:`~affordkb.sim.skills.Skills`, and gets object poses from the
:class:`~affordkb.execution.poses.PoseSource` it is given.
"""
