// The task list: every task's status, refreshed every second, with a cancel button for the live ones.

import { getJSON, sendJSON } from "./api.js";

const LIVE = new Set(["queued", "running"]);
const REFRESH_MS = 1000;

export function startTaskList(table, onError) {
  const body = table.querySelector("tbody");
  let shown = "";
  let inFlight = false;

  const refresh = async () => {
    if (inFlight) return;
    inFlight = true;
    try {
      const { tasks } = await getJSON("/v1/tasks?limit=50");
      const rows = tasks.map((t) => [t.id, t.status, t.request.task, t.request.policy, t.request.seed, t.created_at]);
      const key = JSON.stringify(rows);
      if (key !== shown) {
        shown = key;
        body.replaceChildren(...tasks.map(row));
      }
      table.dataset.refreshedAt = String(Date.now());
    } catch (error) {
      onError(error);
    } finally {
      inFlight = false;
    }
  };

  const row = (task) => {
    const tr = document.createElement("tr");
    tr.dataset.taskId = task.id;
    tr.dataset.status = task.status;
    const link = document.createElement("a");
    link.href = `#/tasks/${task.id}`;
    link.textContent = task.id.slice(0, 8);
    const cells = [
      link,
      badge(task.status),
      task.request.task,
      task.request.policy,
      String(task.request.seed),
      task.request.clock,
      new Date(task.created_at).toLocaleTimeString(),
    ];
    for (const content of cells) {
      const td = document.createElement("td");
      td.append(content);
      tr.append(td);
    }
    const td = document.createElement("td");
    if (LIVE.has(task.status)) {
      const button = document.createElement("button");
      button.className = "cancel";
      button.textContent = "Cancel";
      button.addEventListener("click", async () => {
        button.disabled = true;
        try {
          await sendJSON("DELETE", `/v1/tasks/${task.id}`);
        } catch (error) {
          onError(error);
        }
        refresh();
      });
      td.append(button);
    }
    tr.append(td);
    return tr;
  };

  refresh();
  setInterval(refresh, REFRESH_MS);
  return refresh;
}

export function badge(status) {
  const span = document.createElement("span");
  span.className = `status status-${status}`;
  span.textContent = status;
  return span;
}
