"""A readable transcript of an episode's events, one line each (``doremi run`` without ``--json``)."""

from typing import Any, TextIO


class Transcript:
    def __init__(self, out: TextIO) -> None:
        self.out = out

    def __call__(self, kind: str, sim_time_s: float | None, data: dict[str, Any]) -> None:
        line = self.render(kind, data)
        if line is not None:
            stamp = f"{sim_time_s:6.2f} s" if sim_time_s is not None else "       -"
            print(f"[{stamp}] {line}", file=self.out, flush=True)

    @staticmethod
    def render(kind: str, d: dict[str, Any]) -> str | None:
        if kind == "session_opened":
            return f"task      {d['instruction']!r} (objects: {', '.join(d['objects'])})"
        if kind == "plan":
            if d["done"]:
                return "plan      Done"
            after = ", ".join(d["constraints"]) or "none"
            replan = " (re-plan after the violation)" if d.get("after_violation") else ""
            return f"plan      {d['step']}{replan}   [Constraint: {after}]"
        if kind == "plan_full":
            return "plan      " + " → ".join(d["steps"])
        if kind == "step_started":
            watched = ", ".join(d["constraints"]) or "nothing"
            return f"step {d['step']:<4} {d['skill']}   (monitoring: {watched})"
        if kind == "sim_event" and d["kind"] in (
            "drop",
            "collapse",
            "pick_failure",
            "obstacle_appeared",
            "collision",
            "place_noise",
        ):
            return f"sim       {d['kind']}" + (f": {d['object']}" if d.get("object") else "")
        if kind == "violation":
            if d.get("detection_time_s") is not None:
                detected = f"{d['detection_time_s']:.2f} s after the misalignment"
            elif d.get("ground_truth_satisfied"):
                detected = "a false alarm: the ground truth says it holds"
            else:
                detected = "true, with no sim event to time it from"
            label = "Detector" if d.get("feedback_kind") == "detector" else "Constraint violation"
            return f"VIOLATION {d['constraint']}   ({detected}) → [{label}: {d['feedback']}]"
        if kind == "skill_aborted":
            latency = (
                f", {d['abort_latency_s'] * 1000:.1f} ms after the violation"
                if d.get("abort_latency_s") is not None
                else ""
            )
            return f"abort     {d.get('skill') or 'no skill running'}{latency}"
        if kind == "step_ended":
            return f"step {d['step']:<4} {d['outcome']}" + (
                f": {d['reason']}" if d.get("reason") and d["outcome"] != "aborted_violation" else ""
            )
        if kind == "detector_tick_missed":
            return f"detector  tick {d['tick']} missed: {d['reason']}"
        if kind == "success_check":
            return f"success?  {d['question']}: {'yes' if d['success'] else 'no'}"
        if kind == "scene_description":
            return f"scene     {d['description']}"
        if kind == "goal_checked":
            return f"goal      {'satisfied' if d['goal_satisfied'] else 'NOT satisfied'} (ground truth)"
        if kind == "episode_ended":
            return f"end       {'SUCCESS' if d['success'] else 'FAILURE'} ({d['ended_reason']})"
        return None
