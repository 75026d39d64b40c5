"""The spline stage: keyframes and timing -> the per-frame transform list. Pure numpy.

- :mod:`.cubic`: the seed's cubic spline (natural, clamped, periodic);
- :mod:`.rotation`: Euler angles, quaternions, matrices (scipy's conventions);
- :mod:`.rotspline`: the C2 rotation spline for ``rotation = "quaternion"``;
- :mod:`.curve`: keys + timing -> the pose at any time;
- :mod:`.track`: the :class:`~.track.Track`, one transform per frame;
- :mod:`.checks`: speed, acceleration, gimbal distance, continuity, problems;
- :mod:`.io` and :mod:`.plot`: transforms.json, euler.csv, euler.png, motion.png.

Nothing here imports Mitsuba.
"""
