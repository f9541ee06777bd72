// One task, live while it runs and replayed from its stored events once it has ended: the frame
// each detector tick judged (green or red border, Figures 11-12), the plan as a timeline, each
// constraint's answers over time, and the end (success, times, confusion, film).

import { ProblemError, blobURL, followEvents, getJSON } from "./api.js";
import { badge } from "./tasks.js";

const SVG = "http://www.w3.org/2000/svg";
const FRAME_CACHE = 300; // object URLs kept for scrubbing

function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) {
    if (key === "class") node.className = value;
    else node.setAttribute(key, value);
  }
  node.append(...children.filter((child) => child !== null && child !== undefined));
  return node;
}

const seconds = (value) => (value === null || value === undefined ? "–" : `${Number(value).toFixed(2)} s`);
const millis = (value) => (value === null || value === undefined ? "–" : `${(value * 1000).toFixed(1)} ms`);

export class TaskView {
  constructor(root, taskId, onError) {
    this.root = root;
    this.taskId = taskId;
    this.onError = onError;
    this.abort = new AbortController();
    this.steps = new Map(); // index -> {skill, constraints, outcome, started, ended, replan, violations, aborts}
    this.ticks = []; // ticks with a frame: {frame, sim, verdict, violated}
    this.series = new Map(); // constraint -> [{t, p, satisfied, truth}]
    this.misalignments = [];
    this.operatingPoint = null; // p_yes below this is a "no"
    this.replanNext = false;
    this.selected = null; // index into ticks; null: follow the latest
    this.frames = new Map();
    this.status = null;
    this.renderQueued = false;
    this.build();
  }

  build() {
    this.header = el("div", { class: "view-header" });
    this.image = el("img", { id: "frame", alt: "the frame the detector judged" });
    this.frameBox = el("div", { class: "frame-box", id: "frame-box" }, this.image);
    this.frameCaption = el("div", { class: "frame-caption", id: "frame-caption" }, "no frame yet");
    this.slider = el("input", { type: "range", min: "0", max: "0", value: "0", id: "frame-slider" });
    this.slider.addEventListener("input", () => this.select(Number(this.slider.value)));
    this.play = el("button", { id: "replay" }, "Replay");
    this.play.addEventListener("click", () => this.replay());
    this.timeline = el("ol", { class: "timeline", id: "timeline" });
    this.charts = el("div", { class: "charts", id: "charts" });
    this.summary = el("div", { class: "summary", id: "summary" });
    this.root.replaceChildren(
      this.header,
      el(
        "div",
        { class: "view-grid" },
        el("section", { class: "frame-panel" }, this.frameBox, this.frameCaption, el("div", {}, this.slider, this.play)),
        el("section", {}, el("h3", {}, "Plan"), this.timeline),
      ),
      el(
        "section",
        {},
        el("h3", {}, "Constraints: p(yes) against the operating point"),
        el("p", { class: "legend" }, "dashed: the detector's operating point · red: a \"no\" · grey mark: truly violated (ground truth)"),
        this.charts,
      ),
      this.summary,
    );
  }

  async start() {
    try {
      this.record = await getJSON(`/v1/tasks/${this.taskId}`);
      this.status = this.record.status;
      this.render();
      await followEvents(this.taskId, (kind, event) => this.apply(kind, event), this.abort.signal);
    } catch (error) {
      if (!this.abort.signal.aborted) this.onError(error);
    }
  }

  stop() {
    this.abort.abort();
    clearInterval(this.replayTimer);
    for (const url of this.frames.values()) URL.revokeObjectURL(url);
  }

  apply(kind, event) {
    const data = event.data;
    const t = event.sim_time_s;
    switch (kind) {
      case "task_started":
        this.status = "running";
        break;
      case "plan":
        this.replanNext = Boolean(data.after_violation);
        break;
      case "step_started":
        this.steps.set(data.step, {
          skill: data.skill,
          constraints: data.constraints,
          started: t,
          replan: this.replanNext,
          violations: [],
          aborts: [],
        });
        this.replanNext = false;
        break;
      case "step_ended": {
        const step = this.steps.get(data.step);
        if (step) Object.assign(step, { outcome: data.outcome, ended: t, reason: data.reason });
        break;
      }
      case "violation": {
        const step = this.steps.get(data.step);
        const entry = { constraint: data.constraint, at: t, detection: data.detection_time_s };
        entry.falseAlarm = data.ground_truth_satisfied === true;
        if (step) step.violations.push(entry);
        break;
      }
      case "skill_aborted": {
        const step = this.steps.get(data.step);
        if (step && data.abort_latency_s !== null) step.aborts.push(data.abort_latency_s);
        break;
      }
      case "sim_event":
        if (["drop", "pick_failure", "collapse", "obstacle_appeared"].includes(data.kind)) {
          this.misalignments.push({ kind: data.kind, object: data.object, at: t });
        }
        break;
      case "detector_tick":
        this.tick(data, t);
        break;
      case "task_ended":
      case "task_interrupted":
        this.status = data.status || "interrupted";
        this.finish();
        break;
      default:
        if (kind.startsWith("task_")) this.status = kind.slice(5);
    }
    this.queueRender();
  }

  tick(data, t) {
    if (data.violation_confidence !== undefined) this.operatingPoint = 1 - data.violation_confidence;
    const violated = data.answers.filter((a) => !a.satisfied).map((a) => a.constraint);
    for (const answer of data.answers) {
      if (!this.series.has(answer.constraint)) this.series.set(answer.constraint, []);
      this.series.get(answer.constraint).push({ t, p: answer.p_yes, satisfied: answer.satisfied, truth: answer.truth });
    }
    if (data.frame !== undefined) {
      this.ticks.push({ frame: data.frame, sim: t, verdict: violated.length ? "violation" : "satisfied", violated });
      if (this.selected === null) this.showFrame(this.ticks.length - 1);
    }
  }

  async finish() {
    try {
      this.record = await getJSON(`/v1/tasks/${this.taskId}`);
      this.status = this.record.status;
      this.renderSummary();
      this.queueRender();
    } catch (error) {
      this.onError(error);
    }
  }

  select(index) {
    this.selected = index >= this.ticks.length - 1 && this.live() ? null : index;
    this.showFrame(index);
  }

  replay() {
    clearInterval(this.replayTimer);
    let index = 0;
    this.selected = 0;
    this.replayTimer = setInterval(() => {
      if (index >= this.ticks.length) {
        clearInterval(this.replayTimer);
        return;
      }
      this.selected = index;
      this.showFrame(index++);
    }, 200); // Δt = 0.2 s: the detector's own pace
  }

  live() {
    return this.status === "running" || this.status === "queued";
  }

  // Show the frame of tick `index`; while live only the newest request is fetched, the rest skipped.
  async showFrame(index) {
    const tick = this.ticks[index];
    if (!tick) return;
    this.wanted = index;
    this.frameBox.className = `frame-box verdict-${tick.verdict}`;
    this.frameBox.dataset.verdict = tick.verdict;
    const violated = tick.violated.length ? `  "no": ${tick.violated.join(", ")}` : "";
    this.frameCaption.textContent = `t = ${seconds(tick.sim)}, frame ${tick.frame}${violated}`;
    this.slider.max = String(Math.max(0, this.ticks.length - 1));
    this.slider.value = String(index);
    let url = this.frames.get(tick.frame);
    if (!url) {
      if (this.fetching) return;
      this.fetching = true;
      try {
        url = await blobURL(`/v1/tasks/${this.taskId}/frames/${tick.frame}`, { signal: this.abort.signal });
        this.frames.set(tick.frame, url);
        if (this.frames.size > FRAME_CACHE) {
          const [oldest, oldURL] = this.frames.entries().next().value;
          this.frames.delete(oldest);
          URL.revokeObjectURL(oldURL);
        }
      } catch (error) {
        if (error instanceof ProblemError && error.status === 404) {
          this.frameCaption.textContent += " (frame no longer kept)";
        } else if (!this.abort.signal.aborted) {
          this.onError(error);
        }
      } finally {
        this.fetching = false;
      }
      if (this.wanted !== index) {
        this.showFrame(this.wanted);
        return;
      }
    }
    if (url && this.image.src !== url) {
      this.image.src = url;
      this.image.dataset.frame = String(tick.frame);
    }
  }

  queueRender() {
    if (this.renderQueued) return;
    this.renderQueued = true;
    requestAnimationFrame(() => {
      this.renderQueued = false;
      this.render();
    });
  }

  render() {
    const request = this.record.request;
    this.header.replaceChildren(
      el("h2", {}, `Task ${this.taskId.slice(0, 8)} `, badge(this.status || this.record.status)),
      el(
        "p",
        {},
        `${request.instruction || request.task} · ${request.policy} · seed ${request.seed} · ${request.clock} clock · `,
        `detector ${request.detector === "oracle" ? "ground truth" : "service"}`,
      ),
    );
    this.root.dataset.status = this.status || "";
    this.frameCaption.hidden = false;
    if (request.detector === "oracle" && !this.ticks.length) {
      this.frameCaption.textContent = "ground-truth answers: no frame is judged (the film shows the episode)";
    }
    this.renderTimeline();
    this.renderCharts();
  }

  renderTimeline() {
    const items = [];
    for (const [index, step] of this.steps) {
      const outcome = step.outcome || "running";
      const li = el(
        "li",
        { class: `step outcome-${outcome}`, "data-step": String(index) },
        el("span", { class: "step-index" }, `${index}`),
        step.replan ? el("span", { class: "replan" }, "re-plan") : null,
        el("span", { class: "skill" }, step.skill),
        el("span", { class: "outcome" }, outcome.replaceAll("_", " ")),
        el("span", { class: "when" }, `${seconds(step.started)} → ${step.ended === undefined ? "…" : seconds(step.ended)}`),
        el(
          "div",
          { class: "constraints" },
          step.constraints.length ? `monitored: ${step.constraints.join("; ")}` : "monitored: nothing",
        ),
      );
      step.violations.forEach((v, i) => {
        const latency = step.aborts[i];
        li.append(
          el(
            "div",
            { class: `violation${v.falseAlarm ? " false-alarm" : ""}` },
            `✗ ${v.constraint} violated at ${seconds(v.at)}`,
            v.detection === null || v.detection === undefined
              ? v.falseAlarm
                ? " (false alarm)"
                : ""
              : `, detected ${seconds(v.detection)} after the misalignment`,
            latency === undefined ? "" : `, skill aborted ${millis(latency)} later`,
          ),
        );
      });
      items.push(li);
    }
    for (const m of this.misalignments) {
      const host = [...this.steps.values()].findLast((s) => s.started <= m.at + 1e-6);
      if (!host) continue;
      const index = [...this.steps.entries()].find(([, s]) => s === host)[0];
      const li = items.find((node) => node.dataset.step === String(index));
      li?.append(el("div", { class: "misalignment" }, `⚠ ${m.kind.replaceAll("_", " ")}: ${m.object || ""} at ${seconds(m.at)}`));
    }
    this.timeline.replaceChildren(...items);
  }

  renderCharts() {
    const end = Math.max(1, ...[...this.series.values()].flatMap((points) => points.map((p) => p.t || 0)));
    const charts = [];
    for (const [constraint, points] of this.series) {
      const width = 560;
      const height = 70;
      const x = (t) => 4 + ((t || 0) / end) * (width - 8);
      const y = (p) => 4 + (1 - p) * (height - 8);
      const svg = document.createElementNS(SVG, "svg");
      svg.setAttribute("viewBox", `0 0 ${width} ${height}`);
      svg.setAttribute("class", "chart");
      const add = (tag, attrs) => {
        const node = document.createElementNS(SVG, tag);
        for (const [key, value] of Object.entries(attrs)) node.setAttribute(key, value);
        svg.append(node);
        return node;
      };
      if (this.operatingPoint !== null) {
        const level = y(this.operatingPoint);
        add("line", { x1: 0, x2: width, y1: level, y2: level, class: "operating-point" });
      }
      const value = (point) => (point.p === null ? (point.satisfied ? 1 : 0) : point.p);
      add("polyline", { points: points.map((p) => `${x(p.t)},${y(value(p))}`).join(" "), class: "p-yes" });
      for (const point of points) {
        if (point.truth === false) add("rect", { x: x(point.t) - 2, y: height - 4, width: 4, height: 4, class: "truly-violated" });
        add("circle", { cx: x(point.t), cy: y(value(point)), r: point.satisfied ? 1.5 : 3, class: point.satisfied ? "yes" : "no" });
      }
      const last = points[points.length - 1];
      charts.push(
        el(
          "figure",
          { class: "constraint-chart" },
          el(
            "figcaption",
            {},
            `${constraint} — ${points.length} answers, last p(yes) ${last.p === null ? (last.satisfied ? "yes" : "no") : last.p.toFixed(2)}`,
          ),
          svg,
        ),
      );
    }
    this.charts.replaceChildren(...charts);
  }

  async renderSummary() {
    const { result, status, error, request } = this.record;
    if (!result) {
      this.summary.replaceChildren(el("h3", {}, `Ended ${status}`), el("p", {}, error || ""));
      return;
    }
    const c = result.detector_confusion;
    const detections = result.detection_times_s.map((d) => seconds(d)).join(", ") || "–";
    const aborts = result.abort_latencies_s.map((a) => millis(a)).join(", ") || "–";
    const table = el(
      "table",
      { class: "confusion", id: "confusion" },
      el("tr", {}, el("th", {}), el("th", {}, "truly holds"), el("th", {}, "truly violated")),
      el("tr", {}, el("th", {}, "detector: yes"), el("td", { "data-cell": "tp" }, `TP ${c.tp}`), el("td", { "data-cell": "fp" }, `FP ${c.fp}`)),
      el("tr", {}, el("th", {}, "detector: no"), el("td", { "data-cell": "fn" }, `FN ${c.fn}`), el("td", { "data-cell": "tn" }, `TN ${c.tn}`)),
    );
    const film = el("div", { class: "film" });
    this.summary.replaceChildren(
      el("h3", { id: "outcome", "data-success": String(result.success) }, result.success ? "Success" : `Failed (${result.ended_reason})`),
      el(
        "dl",
        {},
        el("dt", {}, "execution time"),
        el("dd", { id: "exec-time" }, seconds(result.exec_time_s)),
        el("dt", {}, "plans"),
        el("dd", { id: "n-plans" }, String(result.n_plans)),
        el("dt", {}, "violations"),
        el("dd", {}, String(result.violations.length)),
        el("dt", {}, "detection times"),
        el("dd", {}, detections),
        el("dt", {}, "abort latencies"),
        el("dd", {}, aborts),
        el("dt", {}, "detector ticks"),
        el("dd", {}, `${result.detector_ticks} answered, ${result.missed_ticks} missed`),
      ),
      el("h4", {}, "Detector against ground truth"),
      table,
      film,
    );
    if (request.record_video) {
      try {
        const url = await blobURL(`/v1/tasks/${this.taskId}/video`, { signal: this.abort.signal });
        film.replaceChildren(el("h4", {}, "Film"), el("video", { src: url, controls: "", id: "film" }));
      } catch (error) {
        film.textContent = `film: ${error.message}`;
      }
    }
  }
}
