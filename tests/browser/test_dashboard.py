"""The dashboard in a real Chromium against a real orchestrator: an episode submitted from the
form and watched live (frames, the red violation on the timeline, the result), replayed after a
reload, cancelled from the task list, and an invalid field answered at the field."""

import time

import httpx
import pytest
from selenium.common.exceptions import StaleElementReferenceException
from selenium.webdriver.common.by import By
from selenium.webdriver.support import expected_conditions as EC
from selenium.webdriver.support.ui import Select, WebDriverWait

STACK = "Stack blocks in the order of blue, red, and green"
RED = "rgb(220, 40, 40)"  # the CSS --no colour, as getComputedStyle gives it


def field(driver, name):
    return driver.find_element(By.CSS_SELECTOR, f'[data-field="{name}"]')


def type_into(driver, name, text):
    element = field(driver, name)
    element.clear()
    element.send_keys(text)


def open_dashboard(driver, url):
    driver.get(f"{url}/")
    WebDriverWait(driver, 20).until(lambda d: len(Select(field(d, "task")).options) > 0)


def view_status(driver):
    return driver.find_element(By.ID, "task-view").get_attribute("data-status")


def violation_on_timeline(driver):
    """The first violation's text and colour, read in one script: the timeline re-renders as events
    arrive, so an element found in one call may be replaced before the next."""
    return driver.execute_script(
        "const v = document.querySelector('#timeline .violation');"
        "return v ? [v.innerText, getComputedStyle(v).color] : null;"
    )


def row_status(driver, task_id):
    return driver.execute_script(
        "const row = document.querySelector(`#tasks tr[data-task-id='${arguments[0]}']`);"
        "return row ? row.dataset.status : null;",
        task_id,
    )


def test_a_stacking_episode_with_drops_is_watched_live_and_replayed(browser, orchestrator_url, screenshots):
    open_dashboard(browser, orchestrator_url)
    assert Select(field(browser, "clock")).first_selected_option.text == "realtime"  # watching by default
    Select(field(browser, "task")).select_by_value("stack_in_order")
    assert field(browser, "instruction").get_attribute("value") == STACK
    type_into(browser, "seed", "18")  # the README's demo seed: the red block drops in transport
    type_into(browser, "disturbances.drop_p", "0.3")
    browser.find_element(By.ID, "submit-button").click()
    WebDriverWait(browser, 10).until(lambda d: d.current_url.split("#")[-1].startswith("/tasks/"))
    task_id = browser.current_url.split("/tasks/")[-1]

    frames_while_running, violation_shot = set(), None
    deadline = time.monotonic() + 60
    while view_status(browser) not in ("succeeded", "failed") and time.monotonic() < deadline:
        if view_status(browser) == "running":
            frame = browser.find_element(By.ID, "frame").get_attribute("data-frame")
            if frame is not None:
                frames_while_running.add(int(frame))
            box = browser.find_element(By.ID, "frame-box")
            if violation_shot is None and box.get_attribute("data-verdict") == "violation":
                if browser.find_elements(By.CSS_SELECTOR, "#timeline .violation"):
                    violation_shot = screenshots / "dashboard_violation.png"
                    browser.save_screenshot(str(violation_shot))
        time.sleep(0.05)
    assert len(frames_while_running) >= 3, f"the frame did not follow the episode: {frames_while_running}"
    assert violation_shot is not None, "no red frame with a violation on the timeline was seen while it ran"

    outcome = WebDriverWait(browser, 20).until(EC.visibility_of_element_located((By.ID, "outcome")))
    assert outcome.text == "Success" and view_status(browser) == "succeeded"
    violation_text, colour = violation_on_timeline(browser)
    assert "The robot is holding red block violated" in violation_text
    assert "skill aborted" in violation_text and "after the misalignment" in violation_text
    assert colour == RED
    assert browser.find_elements(By.CSS_SELECTOR, "#timeline .replan")  # the re-plan after it
    assert browser.find_elements(By.CSS_SELECTOR, "#charts .constraint-chart")
    result = httpx.get(f"{orchestrator_url}/v1/tasks/{task_id}").json()["result"]
    cells = {c.get_attribute("data-cell"): c.text for c in browser.find_elements(By.CSS_SELECTOR, "#confusion td")}
    confusion = result["detector_confusion"]
    assert cells == {key: f"{key.upper()} {confusion[key]}" for key in ("tp", "fp", "fn", "tn")}
    assert confusion["tn"] >= 2  # the two "no" answers that raised the violation
    WebDriverWait(browser, 20).until(EC.presence_of_element_located((By.ID, "film")))
    browser.save_screenshot(str(screenshots / "dashboard_end.png"))

    # a finished task replays from its stored events and frames
    browser.refresh()
    WebDriverWait(browser, 20).until(EC.visibility_of_element_located((By.ID, "outcome")))
    assert browser.find_element(By.ID, "outcome").text == "Success"
    assert violation_on_timeline(browser) == [violation_text, RED]
    WebDriverWait(browser, 10).until(lambda d: d.find_element(By.ID, "frame").get_attribute("data-frame") is not None)
    browser.find_element(By.ID, "replay").click()
    seen = set()
    deadline = time.monotonic() + 10
    while len(seen) < 3 and time.monotonic() < deadline:
        seen.add(browser.find_element(By.ID, "frame").get_attribute("data-frame"))
        time.sleep(0.05)
    assert len(seen - {None}) >= 3, f"the replay did not step through the stored frames: {seen}"
    browser.save_screenshot(str(screenshots / "dashboard_replay.png"))


def test_a_running_task_is_cancelled_from_the_list(browser, orchestrator_url, screenshots):
    body = {"task": "stack_in_order", "instruction": STACK, "clock": "realtime", "detector": "oracle", "seed": 2}
    task_id = httpx.post(f"{orchestrator_url}/v1/tasks", json=body).json()["id"]
    open_dashboard(browser, orchestrator_url)
    row = f'#tasks tr[data-task-id="{task_id}"]'
    WebDriverWait(browser, 20).until(lambda d: row_status(d, task_id) == "running")
    # the list re-renders when a status changes: a button found just before may be replaced
    WebDriverWait(browser, 10, ignored_exceptions=(StaleElementReferenceException,)).until(
        lambda d: d.find_element(By.CSS_SELECTOR, f"{row} button.cancel").click() or True
    )
    WebDriverWait(browser, 20).until(lambda d: row_status(d, task_id) == "cancelled")
    assert not browser.find_elements(By.CSS_SELECTOR, f"{row} button.cancel")
    assert httpx.get(f"{orchestrator_url}/v1/tasks/{task_id}").json()["status"] == "cancelled"
    browser.save_screenshot(str(screenshots / "dashboard_cancelled.png"))


@pytest.mark.parametrize(
    ("name", "value", "reason"),
    [("disturbances.drop_p", "20", "less than or equal to 10"), ("seed", "-1", "greater than or equal to 0")],
)
def test_an_invalid_field_is_answered_at_the_field(browser, orchestrator_url, name, value, reason):
    open_dashboard(browser, orchestrator_url)
    before = len(httpx.get(f"{orchestrator_url}/v1/tasks").json()["tasks"])
    type_into(browser, name, value)
    browser.find_element(By.ID, "submit-button").click()
    error = WebDriverWait(browser, 10).until(
        EC.visibility_of_element_located((By.CSS_SELECTOR, f'.field-error[data-for="{name}"]'))
    )
    assert reason in error.text
    assert "invalid" in field(browser, name).get_attribute("class")
    assert len(httpx.get(f"{orchestrator_url}/v1/tasks").json()["tasks"]) == before  # nothing was submitted
