"""What an episode measures: detector confusion, detection times, abort latencies, steps."""

from dataclasses import dataclass, field

from schemas.confusion import Confusion
from schemas.orchestrator import StepRecord, Violation
from schemas.sim import SimEvent

# Sim events that misalign plan and execution (5.1, 5.2.1): each one starts a detection-time clock.
MISALIGNMENT_EVENTS = frozenset({"drop", "pick_failure", "collapse", "obstacle_appeared"})
# What the episode record keeps of the sim's ground truth (the paired analysis reads it; no policy
# does): misalignments, unmet preconditions of open-loop skills, skill starts with the goal's state,
# grasps and releases (hold intervals: Theorem 1's exposure to drops, docs/theory.md).
GROUND_TRUTH_EVENTS = MISALIGNMENT_EVENTS | {"precondition_unmet", "skill_started", "grasped", "released"}


@dataclass
class EpisodeRecorder:
    confusion: Confusion = field(default_factory=Confusion)
    steps: list[StepRecord] = field(default_factory=list)
    violations: list[Violation] = field(default_factory=list)
    detection_times_s: list[float] = field(default_factory=list)
    abort_latencies_s: list[float] = field(default_factory=list)
    tick_lateness_s: list[float] = field(default_factory=list)  # realtime: tick start minus its deadline
    tick_steps: list[int] = field(default_factory=list)  # the step of each tick
    pending_misalignments: list[SimEvent] = field(default_factory=list)
    misalignments: list[SimEvent] = field(default_factory=list)
    ground_truth: list[SimEvent] = field(default_factory=list)
    missed_ticks: int = 0
    consecutive_missed: int = 0  # across steps: the fault policy's counter
    detector_ticks: int = 0

    def missed_share(self) -> float:
        """Missed ticks over all ticks of the episode (0 before the first)."""
        total = self.missed_ticks + self.detector_ticks
        return self.missed_ticks / total if total else 0.0

    def label(self, detected_satisfied: bool, truly_satisfied: bool) -> None:
        """C.3: positive = the constraint holds. TP: no violation, correctly; TN: a violation, correctly."""
        self.confusion.add(detected_satisfied, truly_satisfied)

    def sim_event(self, event: SimEvent) -> None:
        if event.kind in GROUND_TRUTH_EVENTS:
            self.ground_truth.append(event)
        if event.kind == "grasped":
            # the plan acted on the object again (a re-pick after a tower collapsed, say): its earlier
            # misalignments were handled without a violation, and a later violation about the object
            # detects a later one, not these (they stay counted as undetected)
            self.pending_misalignments = [e for e in self.pending_misalignments if e.object != event.object]
        if event.kind in MISALIGNMENT_EVENTS:
            self.pending_misalignments.append(event)
            self.misalignments.append(event)

    def violation_raised(self, sim_time_s: float, objects: tuple[str, ...] = ()) -> float | None:
        """Detection time of the misalignment this violation detects: the earliest undetected one
        about an object of the constraint, else the earliest undetected one; None when there is none
        (a false alarm, or a misalignment the sim reported no event for)."""
        earlier = [e for e in self.pending_misalignments if e.sim_time_s <= sim_time_s + 1e-9]
        if not earlier:
            return None
        matched = next((e for e in earlier if e.object in objects), earlier[0])
        self.pending_misalignments.remove(matched)
        detection = sim_time_s - matched.sim_time_s
        self.detection_times_s.append(round(detection, 6))
        return detection
