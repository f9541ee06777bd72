"""The dashboard against an orchestrator with tokens, in a real Chromium: without a token the page
says the API refused it; with a client's token typed into its field it lists that client's tasks
and never another's."""

import httpx
import pytest
from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import WebDriverWait

from tests.browser.conftest import serving

ALICE = "alice-0123456789abcdef"
BOB = "bob-0123456789abcdef0"
TASK = {
    "task": "stack_in_order",
    "instruction": "Stack blocks in the order of blue, red, and green",
    "detector": "oracle",
    "clock": "fast",
}


@pytest.fixture(scope="module")
def secured_url(tmp_path_factory):
    with serving(tmp_path_factory, "secured", {"ORCH_TOKENS": f"alice:{ALICE},bob:{BOB}"}) as url:
        yield url


def listed(driver) -> set[str]:
    return {
        row.get_attribute("data-task-id") for row in driver.find_elements(By.CSS_SELECTOR, "tbody tr[data-task-id]")
    }


def use_token(driver, token: str) -> None:
    field = driver.find_element(By.ID, "token")
    field.clear()
    field.send_keys(token)
    driver.execute_script("arguments[0].dispatchEvent(new Event('change'))", field)


def test_the_page_needs_a_token_and_shows_only_its_clients_tasks(browser, secured_url):
    mine = httpx.post(f"{secured_url}/v1/tasks", json=TASK, headers={"Authorization": f"Bearer {ALICE}"}, timeout=30)
    assert mine.status_code == 202, mine.text
    browser.get(f"{secured_url}/")
    browser.execute_script("localStorage.clear()")
    browser.get(f"{secured_url}/")
    errors = WebDriverWait(browser, 20).until(
        lambda d: d.find_element(By.ID, "errors") if d.find_element(By.ID, "errors").is_displayed() else None
    )
    assert "bearer token" in errors.text
    assert listed(browser) == set()

    use_token(browser, ALICE)
    WebDriverWait(browser, 20).until(lambda d: mine.json()["id"] in listed(d))

    use_token(browser, BOB)
    browser.refresh()  # the list starts again with bob's token (kept in the page's storage)
    WebDriverWait(browser, 20).until(lambda d: d.find_element(By.ID, "tasks").get_attribute("data-refreshed-at"))
    assert listed(browser) == set()
    assert browser.execute_script("return localStorage.getItem('doremi.token')") == BOB
