// The task API as the page uses it: JSON with problem errors, the event stream, frames and films.
// Every request carries `Authorization: Bearer <token>` when a token is set in the page.

const TOKEN_KEY = "doremi.token";

export function token() {
  return localStorage.getItem(TOKEN_KEY) || "";
}

export function setToken(value) {
  if (value) localStorage.setItem(TOKEN_KEY, value);
  else localStorage.removeItem(TOKEN_KEY);
}

function headers(extra = {}) {
  const t = token();
  return t ? { ...extra, Authorization: `Bearer ${t}` } : extra;
}

// An error answer of the API: its RFC 9457 problem (title, detail, errors: [{field, reason}]).
export class ProblemError extends Error {
  constructor(status, problem) {
    super(problem.detail || problem.title || `HTTP ${status}`);
    this.status = status;
    this.problem = problem;
  }
}

async function checked(response) {
  if (response.ok) return response;
  let problem;
  try {
    problem = await response.json();
  } catch {
    problem = { title: `HTTP ${response.status}`, status: response.status };
  }
  throw new ProblemError(response.status, problem);
}

export async function getJSON(path, { signal } = {}) {
  const response = await checked(await fetch(path, { headers: headers(), signal }));
  return response.json();
}

export async function sendJSON(method, path, body) {
  const init = { method, headers: headers(body === undefined ? {} : { "Content-Type": "application/json" }) };
  if (body !== undefined) init.body = JSON.stringify(body);
  const response = await checked(await fetch(path, init));
  return response.json();
}

// A binary resource (a frame, a film) as an object URL; the caller revokes it.
export async function blobURL(path, { signal } = {}) {
  const response = await checked(await fetch(path, { headers: headers(), signal }));
  return URL.createObjectURL(await response.blob());
}

// The last event of a task's stream: the end of its run, or its interruption by a restart.
const LAST_EVENTS = new Set(["task_ended", "task_interrupted"]);

// Follow a task's events (Server-Sent Events read through fetch, so the token header goes with
// them): replayed from the store for a finished task, then live. Calls onEvent(kind, event) for
// each; a stream that closes before the task's last event is reopened after the last seq seen.
export async function followEvents(taskId, onEvent, signal) {
  let lastSeq = -1;
  let ended = false;
  for (let attempt = 0; !signal.aborted && !ended; attempt++) {
    try {
      const path = `/v1/tasks/${taskId}/events?after=${lastSeq}`;
      const response = await checked(await fetch(path, { headers: headers(), signal }));
      const reader = response.body.pipeThrough(new TextDecoderStream()).getReader();
      let buffer = "";
      for (;;) {
        const { value, done } = await reader.read();
        if (done) break;
        buffer += value;
        let end;
        while ((end = buffer.indexOf("\n\n")) >= 0) {
          const block = buffer.slice(0, end);
          buffer = buffer.slice(end + 2);
          const event = parseBlock(block);
          if (event) {
            lastSeq = event.seq;
            ended ||= LAST_EVENTS.has(event.kind);
            onEvent(event.kind, event);
          }
        }
      }
      attempt = 0;
    } catch (error) {
      if (signal.aborted || error instanceof ProblemError) throw error;
    }
    if (!ended) await new Promise((resolve) => setTimeout(resolve, Math.min(5000, 250 * 2 ** attempt)));
  }
}

function parseBlock(block) {
  const data = [];
  for (const line of block.split("\n")) {
    if (line.startsWith("data:")) data.push(line.slice(5).trimStart());
  }
  return data.length ? JSON.parse(data.join("\n")) : null; // comments (keep-alives) carry no data
}
