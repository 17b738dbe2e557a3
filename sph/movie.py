"""Movies: a matplotlib figure redrawn frame by frame into an animated GIF or an MP4.

Used by ``sph plot ... --movie OUT.gif`` (sph.plot draws the frames).  GIFs are
written by Pillow (which comes with matplotlib), MP4s by ffmpeg, which must be on the
PATH.  Imports no compiled code.
"""
import os
import sys
import time

from matplotlib import animation

FPS = 5               # frames per second: a KH run's 21 outputs last about 4 s
PROGRESS_AFTER = 2.0  # seconds before a progress bar appears
BAR_WIDTH = 30


class MovieError(ValueError):
    """A movie that cannot be written (unknown format, no ffmpeg)."""


def movie_writer(out, fps=FPS):
    """The matplotlib writer for `out`'s extension: .gif (Pillow) or .mp4 (ffmpeg)."""
    ext = os.path.splitext(out)[1].lower()
    if ext == ".gif":
        return animation.PillowWriter(fps=fps)
    if ext == ".mp4":
        if not animation.FFMpegWriter.isAvailable():
            raise MovieError(f"{out}: an MP4 needs ffmpeg, which is not on the PATH: "
                             "install it (e.g. apt-get install ffmpeg) or write a .gif")
        return animation.FFMpegWriter(fps=fps)
    raise MovieError(f"{out}: a movie is a .gif or an .mp4 file")


def with_progress(items, what, stream=None, after=PROGRESS_AFTER):
    """Yield the items one by one; once `after` seconds have passed, show how many are
    done as a text bar on `stream` (stderr), only if it is a terminal (a log file or
    a test gets no carriage returns)."""
    stream = sys.stderr if stream is None else stream
    show = stream.isatty()
    start, drawn = time.monotonic(), False
    for done, item in enumerate(items, 1):
        yield item
        if show and time.monotonic() - start >= after:
            filled = BAR_WIDTH * done // len(items)
            stream.write(f"\r{what} [{'#' * filled:<{BAR_WIDTH}s}] {done}/{len(items)}")
            stream.flush()
            drawn = True
    if drawn:
        stream.write("\n")


def write_movie(fig, frames, draw, out, dpi=80, fps=FPS):
    """Call draw(frame) for each of `frames` and grab `fig` after each into `out`."""
    writer = movie_writer(out, fps)
    with writer.saving(fig, out, dpi):
        for frame in with_progress(frames, f"writing {out}"):
            draw(frame)
            writer.grab_frame()
    return out
