"""The frames the detector judged, for the dashboard (``GET /v1/tasks/{id}/frames/{frame}``).

While an episode runs, the observer puts each frame it sent to the detector into the task's
:class:`FrameRing` — the JPEG bytes the sim returned, as they are: no decoding or encoding on
the monitor's tick, one ``deque.append``. Frames are numbered from 0 per episode and the
``detector_tick`` event that judged a frame names it (``data.frame``). The ring keeps the last
``ORCH_FRAMES_KEPT`` frames (256 by default: 51 s of monitoring at Δt = 0.2 s, about 2.5 MB of
224² JPEGs); when the episode ends the manager stores what the ring holds beside the task's
events, so a finished task replays with its frames. Older ticks keep their verdicts but not
their frames; the episode's film (``record_video``) has every one.
"""

from collections import deque
from dataclasses import dataclass


@dataclass(frozen=True)
class JudgedFrame:
    index: int
    sim_time_s: float | None
    media_type: str
    image: bytes


class FrameRing:
    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self.frames: deque[JudgedFrame] = deque(maxlen=capacity)
        self.next_index = 0

    def put(self, image: bytes, media_type: str, sim_time_s: float | None) -> int:
        """Keep ``image`` (dropping the oldest when full); its frame number for the tick event."""
        index = self.next_index
        self.next_index += 1
        self.frames.append(JudgedFrame(index, sim_time_s, media_type, image))
        return index

    def get(self, index: int) -> JudgedFrame | None:
        if not self.frames or index < self.frames[0].index or index > self.frames[-1].index:
            return None
        return self.frames[index - self.frames[0].index]  # consecutive numbers: the offset is the position
