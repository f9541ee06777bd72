"""Episode films (paper Figures 11-12): the camera view of an episode at real speed, each frame
bordered by the verdict of the latest detector tick, green (every constraint answered "yes") or red
(a "no", C.4), captioned with the sim time, the running skill, its constraints and that verdict.

They are made below the REST API, by the orchestrator that runs the episode, for
``GET /v1/tasks/{id}/video`` and ``doremi run --video``; ``doremi video`` (evaluation/) uses the
same recorder.

- ``render``: frames to an annotated MP4 or GIF (OpenCV, Pillow);
- ``recorder``: what an episode's events and frames say goes into its film, and the sim wrapper
  that hands the recorder every frame;
- ``film``: one task's film, from the episode's services to the written file, and the retention
  limit of the films directory (``prune_videos``).

Importing this package loads neither OpenCV nor NumPy; ``film`` loads the recorder when a film
is made.
"""

from orchestrator.films.film import EpisodeFilm, prune_videos, task_video_path

__all__ = ["EpisodeFilm", "prune_videos", "task_video_path"]
