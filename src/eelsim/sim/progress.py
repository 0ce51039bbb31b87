"""The one progress bar of eelsim: a tqdm bar over simulated seconds."""

from __future__ import annotations

__all__ = ["progress_bar", "progress_callback"]

_FORMAT = "{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} s [{elapsed}<{remaining}]"


def progress_bar(total: float, initial: float = 0.0):
    """(bar, tick): a tqdm bar over ``total`` simulated seconds and ``tick(step)`` advancing it.

    Steps are clamped to the total: summed float steps overshoot it by rounding (4000 × 0.005 =
    20.0000000000003), which makes tqdm warn. Close the bar when done.
    """
    from tqdm.auto import tqdm

    bar = tqdm(total=total, initial=initial, unit="s", desc="simulating", bar_format=_FORMAT)

    def tick(step):
        bar.update(max(0.0, min(step, bar.total - bar.n)))

    return bar, tick


def progress_callback(progress, duration: float):
    """(bar or None, tick) for ``simulate``'s ``progress`` argument: True → a bar, a callable → itself,
    anything false → a no-op."""
    if progress is True:
        return progress_bar(duration)
    if callable(progress):
        return None, progress
    return None, None
