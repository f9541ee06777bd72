// The dashboard: the submit form, the task list and one task's view (#/tasks/{id}).

import { setToken, token } from "./api.js";
import { setUpForm } from "./submit.js";
import { startTaskList } from "./tasks.js";
import { TaskView } from "./view.js";

const errors = document.querySelector("#errors");
const showError = (error) => {
  errors.textContent = error.message || String(error);
  errors.hidden = false;
};

const tokenInput = document.querySelector("#token");
tokenInput.value = token();
tokenInput.addEventListener("change", () => setToken(tokenInput.value.trim()));

let view = null;
const route = () => {
  view?.stop();
  view = null;
  errors.hidden = true;
  const match = location.hash.match(/^#\/tasks\/([0-9a-f]+)$/);
  const root = document.querySelector("#task-view");
  root.dataset.status = "";
  if (match) {
    view = new TaskView(root, match[1], showError);
    view.start();
  } else {
    const hint = document.createElement("p");
    hint.className = "hint";
    hint.textContent = "Run an episode, or pick a task from the list to watch it (live, or replayed once it has ended).";
    root.replaceChildren(hint);
  }
};

const refreshList = startTaskList(document.querySelector("#tasks"), showError);
setUpForm(document.querySelector("#submit"), (id) => {
  refreshList();
  location.hash = `#/tasks/${id}`;
}).catch(showError);
window.addEventListener("hashchange", route);
route();
