"""The diff stage: two render output folders -> a noise-aware verdict, per frame.

:mod:`.folder` reads an output folder, :mod:`.stats` holds the z-tests,
:mod:`.compare` runs them (and FLIP, flicker, the motion check), :mod:`.html`
writes the report page. ``python -m shakehead.diff`` is the command line.
"""
