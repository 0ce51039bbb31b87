"""Layer 10, what a swim looks like: the figures of a run (:mod:`.plots`, drawn by :mod:`.figures`),
its animation (:mod:`.animate`: GIF or MP4) and the interactive HTML viewer (:mod:`.view`).

They read results (:mod:`eelsim.io`) and write files atomically; nothing below imports them.
"""
