"""shakehead: keyframed poses of a mesh -> cubic-spline motion -> Mitsuba frames -> MP4.

The motion core (:mod:`shakehead.scene`, :mod:`shakehead.cubic`,
:mod:`shakehead.rotation`, :mod:`shakehead.track`) is pure numpy and never
imports Mitsuba; :mod:`shakehead.renderer` is the only module that does.
"""

__version__ = "0.1.0"
