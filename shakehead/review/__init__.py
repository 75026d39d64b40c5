"""The review page: ``out/<name>/review.html``, one self-contained page per render folder.

:mod:`.views` renders the orientation sheet (frame 0's pose from the six
axes), :mod:`.page` assembles the page from what is on disk (report.json,
transforms.json, the frames, the plots, the views), so that
``python -m shakehead.review OUT_DIR`` can rebuild it at any time.
"""

from .page import build_page, write_page

__all__ = ["build_page", "write_page"]
