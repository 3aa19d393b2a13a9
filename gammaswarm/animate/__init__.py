"""``gammaswarm animate``: a run drawn as the paper's arena, as GIF or MP4.

``gammaswarm.animate.movie`` draws (``movie_from_run``, ``movie_from_dataset``,
``render``); ``gammaswarm.animate.cli`` is the command. This package's import loads
neither numpy nor matplotlib.
"""

SUFFIXES = (".gif", ".mp4")
VIDEO_INSTALL = 'pip install "gammaswarm[video]"'
DEFAULT_DURATION = 20.0  # seconds of a movie when --ticks-per-frame is not given
