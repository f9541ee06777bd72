// The submit form: choices come from the API's own schema (/openapi.json), example instructions
// from the paper's tasks (5.1, 5.2); errors of the API's problem JSON are shown at their fields.

import { ProblemError, getJSON, sendJSON } from "./api.js";

// The instructions of the paper's task families, in the phrasing the sim parses.
const EXAMPLES = {
  stack_in_order: [
    "Stack blocks in the order of blue, red, and green",
    "Stack blocks in the order of red, green, and blue",
    "Stack blocks in the order of green, yellow, red, and blue",
  ],
  pick_place: ["Pick the red block and place it in the fixture", "Pick the blue block and place it in the fixture"],
  move_box: ["Move the red box from place A to place B"],
  prepare_food: ["Put the apple, banana and lemon on the plate"],
  obstacle_avoidance: ["Reach the finish line which is 15m in front of you"],
};
const SCENE_OF_TASK = {
  stack_in_order: "tabletop",
  pick_place: "tabletop",
  move_box: "room",
  prepare_food: "room",
  obstacle_avoidance: "room",
};

function enumOf(property) {
  if (property.enum) return property.enum;
  return (property.anyOf || []).flatMap((option) => option.enum || []);
}

function fill(select, values, selected) {
  select.replaceChildren(...values.map((value) => new Option(value, value, false, value === selected)));
}

export async function setUpForm(form, onSubmitted) {
  const schema = (await getJSON("/openapi.json")).components.schemas.TaskCreate.properties;
  const field = (name) => form.querySelector(`[data-field="${name}"]`);
  fill(field("scene"), enumOf(schema.scene), "tabletop");
  fill(field("policy"), enumOf(schema.policy), "doremi");
  fill(field("clock"), enumOf(schema.clock), "realtime"); // watching: the world moves at its own pace
  fill(field("detector"), enumOf(schema.detector), "service");
  const tasks = enumOf(schema.task);
  const examples = form.querySelector("#instruction-examples");

  const sceneChanged = () => {
    const scene = field("scene").value;
    const current = field("task").value;
    // the scene's tasks, in the order of the examples (the paper's headline task first)
    const ofScene = Object.keys(EXAMPLES).filter((task) => tasks.includes(task) && SCENE_OF_TASK[task] === scene);
    fill(field("task"), ofScene, ofScene.includes(current) ? current : ofScene[0]);
    taskChanged();
  };
  const taskChanged = () => {
    const options = EXAMPLES[field("task").value] || [];
    examples.replaceChildren(...options.map((text) => new Option(text, text)));
    if (!options.includes(field("instruction").value)) field("instruction").value = options[0] || "";
  };
  field("scene").addEventListener("change", sceneChanged);
  field("task").addEventListener("change", taskChanged);
  sceneChanged();

  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    clearErrors(form);
    const number = (name) => (field(name).value === "" ? undefined : Number(field(name).value));
    const body = {
      scene: field("scene").value,
      task: field("task").value,
      instruction: field("instruction").value || undefined,
      policy: field("policy").value,
      seed: number("seed"),
      clock: field("clock").value,
      detector: field("detector").value,
      record_video: field("record_video").checked,
      disturbances: {
        drop_p: number("disturbances.drop_p"),
        place_noise_cm: number("disturbances.place_noise_cm"),
        pick_failure_p: number("disturbances.pick_failure_p"),
        obstacle_density: number("disturbances.obstacle_density"),
      },
    };
    try {
      const accepted = await sendJSON("POST", "/v1/tasks", body);
      onSubmitted(accepted.id);
    } catch (error) {
      showErrors(form, error);
    }
  });
}

function clearErrors(form) {
  form.querySelectorAll(".field-error").forEach((node) => node.remove());
  form.querySelectorAll(".invalid").forEach((node) => node.classList.remove("invalid"));
  form.querySelector(".form-error").textContent = "";
}

function showErrors(form, error) {
  const general = form.querySelector(".form-error");
  if (!(error instanceof ProblemError)) {
    general.textContent = String(error);
    return;
  }
  const unplaced = [];
  for (const { field, reason } of error.problem.errors || []) {
    const name = field.replace(/^body\.?/, "");
    const input = name && form.querySelector(`[data-field="${name}"]`);
    if (!input) {
      unplaced.push(name ? `${name}: ${reason}` : reason);
      continue;
    }
    input.classList.add("invalid");
    const note = document.createElement("span");
    note.className = "field-error";
    note.dataset.for = name;
    note.textContent = reason;
    input.insertAdjacentElement("afterend", note);
  }
  if (unplaced.length || !(error.problem.errors || []).length) {
    general.textContent = [error.problem.title, ...unplaced].filter(Boolean).join(": ") || error.message;
  }
}
