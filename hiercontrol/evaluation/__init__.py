"""Evaluation: the episode loop, the ``hiercontrol run`` assembly, the course run (Sec. 3.2), the
success grid (Fig. 11, 12), plots and video."""
