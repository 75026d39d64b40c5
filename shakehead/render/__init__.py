"""The render stage: a Track -> frames, through Mitsuba 3.

- :mod:`.variant`: which Mitsuba variant can run here (CUDA, LLVM, scalar), and why;
- :mod:`.mitsuba_scene`: the Mitsuba scene description of a shakehead scene;
- :mod:`.renderer`: :class:`~.renderer.Renderer`, built once, renders given frames of a track;
- :mod:`.export`: one frame's scene as Mitsuba XML + PLY.

``python -m shakehead.render`` is the command line (:mod:`.__main__`). Importing
this package does not import Mitsuba; building a Renderer does.
"""
