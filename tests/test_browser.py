"""The threshold explorer of notebook 01 in a real browser (JupyterLab + headless Chromium).

A user's path: JupyterLab opens ``notebooks/01_segmentation.ipynb``, Run All
draws the explorer (:class:`rowlib.study.explore.SegmentationExplorer`), its sliders
show their full names, and moving a slider with the keyboard redraws the mask.

Everything runs in a temporary folder: a copy of ``rowlib/``, ``data/`` and the
notebook (with papermill's injected parameters, ``interactive=True`` and the
CRBD folder beside the real repository), a JupyterLab on 127.0.0.1 with its own
token, port, config, data and runtime folders, and Chromium with a fresh
profile. Nothing is written into the repository or ``$HOME``; the server (with
its kernel) and the browser are always stopped.

Needs Debian's ``chromium`` and ``chromium-driver`` and the ``selenium``
package (``.ci/run`` installs them); skipped otherwise. Marked ``browser``:
``pytest -m "not browser"`` leaves it out. A screenshot of the explorer is
kept in the test's temporary folder (``explorer.png``).
"""

from __future__ import annotations

import importlib.util
import json
import os
import secrets
import shutil
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
NOTEBOOK = "01_segmentation.ipynb"
CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
TOTAL_TIMEOUT_S = 300.0  # the whole test, server start to the redrawn mask
# papermill parameters of the copy: one twin frame and one photo per crop keep the run short
PARAMETERS = dict(interactive=True, n_twin=1, n_real=1)

pytestmark = pytest.mark.browser

for _path, _package in [(CHROMIUM, "chromium"), (CHROMEDRIVER, "chromium-driver")]:
    if not os.access(_path, os.X_OK):
        pytest.skip(f"{_path} not found (apt-get install {_package})", allow_module_level=True)
# found, not imported: jupyterlab and papermill take seconds to import, which every run of the
# suite would pay at collection even with -m "not browser"
for _module in ("jupyterlab", "papermill"):
    if importlib.util.find_spec(_module) is None:
        pytest.skip(f"{_module} is not installed (environment.txt)", allow_module_level=True)
webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed (environment.txt)")

from selenium.common.exceptions import TimeoutException  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.common.keys import Keys  # noqa: E402
from selenium.webdriver.support.ui import WebDriverWait  # noqa: E402


class Deadline:
    """Seconds left of :data:`TOTAL_TIMEOUT_S` for each wait."""

    def __init__(self, seconds):
        self.end = time.monotonic() + seconds

    def left(self, step):
        left = self.end - time.monotonic()
        if left <= 0:
            pytest.fail(f"the browser test ran out of its {TOTAL_TIMEOUT_S:.0f} s before: {step}")
        return left


@pytest.fixture(scope="module")
def deadline():
    return Deadline(TOTAL_TIMEOUT_S)


def _stop(proc, timeout_s=15.0):
    """Stop a process started with ``start_new_session=True`` and its children (its own group)."""
    if proc.poll() is not None:
        return
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=timeout_s)
            return
        except subprocess.TimeoutExpired:
            continue


@pytest.fixture(scope="module")
def lab(tmp_path_factory, deadline):
    """A JupyterLab on 127.0.0.1 serving a copy of the notebook; yields (base URL, token, folder)."""
    import nbformat
    from papermill.iorw import load_notebook_node
    from papermill.parameterize import parameterize_notebook

    from rowlib.study import crbd

    tmp = tmp_path_factory.mktemp("browser")
    repo = tmp / "repo"
    for name in ("rowlib", "data"):
        shutil.copytree(REPO / name, repo / name, ignore=shutil.ignore_patterns("__pycache__"))
    notebooks = repo / "notebooks"
    notebooks.mkdir()
    # the real CRBD split beside the real repository (never copied); the copy's default would miss it
    parameters = dict(PARAMETERS, crbd_dir=str(crbd.DEFAULT_CRBD_DIR))
    nb = parameterize_notebook(load_notebook_node(str(REPO / "notebooks" / NOTEBOOK)), parameters)
    nbformat.write(nb, notebooks / NOTEBOOK)

    home = tmp / "home"
    env = dict(os.environ, HOME=str(home), XDG_CONFIG_HOME=str(home / ".config"), XDG_CACHE_HOME=str(home / ".cache"),
               PYTHONPATH=str(repo))
    for var, sub in [("JUPYTER_CONFIG_DIR", "config"), ("JUPYTER_DATA_DIR", "data"),
                     ("JUPYTER_RUNTIME_DIR", "runtime"), ("IPYTHONDIR", "ipython"),
                     ("JUPYTERLAB_SETTINGS_DIR", "lab-settings"), ("JUPYTERLAB_WORKSPACES_DIR", "lab-workspaces")]:
        env[var] = str(home / sub)
        (home / sub).mkdir(parents=True)
    # no news or update questions: a toast over the notebook, and no fetching from outside
    notification = home / "lab-settings" / "@jupyterlab" / "apputils-extension" / "notification.jupyterlab-settings"
    notification.parent.mkdir(parents=True)
    notification.write_text(json.dumps({"fetchNews": "false", "checkForUpdates": False}))
    token = secrets.token_hex(24)
    log = open(tmp / "jupyterlab.log", "wb")
    cmd = [sys.executable, "-m", "jupyterlab", "--no-browser", "--allow-root",
           "--ServerApp.ip=127.0.0.1", "--ServerApp.port=0",  # the OS picks a free port
           f"--ServerApp.token={token}", f"--ServerApp.root_dir={notebooks}",
           "--LabApp.news_url=None", "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
           "--LabApp.extension_manager=readonly"]
    proc = subprocess.Popen(cmd, cwd=tmp, env=env, stdin=subprocess.DEVNULL, stdout=log,
                            stderr=subprocess.STDOUT, start_new_session=True)
    try:
        url = _wait_for_server(proc, home / "runtime", token, tmp / "jupyterlab.log", deadline)
        yield url, token, tmp
    finally:
        _stop(proc)
        log.close()


def _wait_for_server(proc, runtime_dir, token, log_path, deadline):
    """The server's URL once ``/api/status`` answers; fails with the server's log if it dies."""
    url = None
    while True:
        if proc.poll() is not None:
            pytest.fail(f"JupyterLab exited with {proc.returncode}:\n{log_path.read_text(errors='replace')[-3000:]}")
        deadline.left("JupyterLab answered (log: %s)" % log_path)
        if url is None:
            for info in runtime_dir.glob("jpserver-*.json"):
                server = json.loads(info.read_text())
                if server.get("pid") == proc.pid:
                    url = f"http://127.0.0.1:{server['port']}"
        if url is not None:
            try:
                with urllib.request.urlopen(f"{url}/api/status?token={token}", timeout=5) as response:
                    if response.status == 200:
                        return url
            except OSError:
                pass
        time.sleep(0.3)


@pytest.fixture(scope="module")
def browser(lab):
    """Headless Chromium through chromedriver, with a fresh profile; always quit."""
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    _, _, tmp = lab
    # a HOME of its own too: Chromium keeps its crash reports under ~/.config whatever the profile
    home = tmp / "chromium-home"
    env = dict(os.environ, HOME=str(home), XDG_CONFIG_HOME=str(home / ".config"), XDG_CACHE_HOME=str(home / ".cache"))
    options = Options()
    options.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--disable-quic",
                "--no-first-run", "--disable-background-networking", "--disable-component-update",
                "--disable-sync", "--window-size=1400,1400", f"--user-data-dir={tmp / 'chromium-profile'}"):
        options.add_argument(arg)
    service = Service(CHROMEDRIVER, log_output=str(tmp / "chromedriver.log"), env=env)
    driver = webdriver.Chrome(service=service, options=options)
    try:
        driver.set_page_load_timeout(60)
        driver.set_script_timeout(30)
        yield driver
    finally:
        driver.quit()


# A hash of the pixels the browser shows in the explorer's <img> (drawn into a canvas),
# so that the check is on what is displayed, not only on the element's src.
PIXEL_DIGEST_JS = """
const img = arguments[0];
if (!img.complete || img.naturalWidth === 0) return null;
const canvas = document.createElement('canvas');
canvas.width = img.naturalWidth; canvas.height = img.naturalHeight;
const ctx = canvas.getContext('2d');
ctx.drawImage(img, 0, 0);
const data = ctx.getImageData(0, 0, canvas.width, canvas.height).data;
let h1 = 0x811c9dc5, h2 = 0;
for (let i = 0; i < data.length; i++) { h1 = Math.imul(h1 ^ data[i], 16777619) >>> 0; h2 = (h2 + data[i]) >>> 0; }
return img.naturalWidth + 'x' + img.naturalHeight + ':' + h1.toString(16) + ':' + h2;
"""


def _wait(driver, deadline, step, condition, *, at_most_s=120.0):
    try:
        return WebDriverWait(driver, min(at_most_s, deadline.left(step)), poll_frequency=0.25).until(condition)
    except TimeoutException:
        errors = [e.text for e in driver.find_elements(By.CSS_SELECTOR, ".jp-OutputArea-output") if "Error" in e.text]
        pytest.fail(f"timed out waiting for: {step}" + (f"\nnotebook errors:\n{errors[-1][-3000:]}" if errors else ""))


def _explorer(driver):
    """The explorer's box once its four sliders and the mask image are drawn, else False."""
    for e in driver.find_elements(By.CSS_SELECTOR, ".jp-OutputArea-output"):
        if "Traceback" in e.text:
            pytest.fail(f"the notebook raised:\n{e.text[-3000:]}")
    for box in driver.find_elements(By.CSS_SELECTOR, ".jp-OutputArea-output .widget-vbox"):
        sliders = box.find_elements(By.CSS_SELECTOR, ".widget-slider")
        images = box.find_elements(By.CSS_SELECTOR, ".widget-image")
        if len(sliders) == 4 and images and images[0].get_attribute("src"):
            return box
    return False


def _descriptions():
    """The explorer's slider names, from rowlib itself (a 2x2 grey image is enough)."""
    import numpy as np

    from rowlib.study.explore import SegmentationExplorer

    explorer = SegmentationExplorer(np.full((2, 2, 3), 128, np.uint8), target_ab=(0.0, 0.0))
    return {key: s.description for key, s in explorer.sliders.items()}


def test_explorer_sliders_redraw_the_mask_in_jupyterlab(lab, browser, deadline):
    url, token, tmp = lab
    driver = browser
    driver.get(f"{url}/lab/tree/{NOTEBOOK}?token={token}")
    # Run > Run All Cells, once the notebook is open, its kernel idle and the command enabled
    # (run before the kernel is there, JupyterLab asks for one in a dialog)
    _wait(driver, deadline, "the notebook open in JupyterLab",
          lambda d: d.find_elements(By.CSS_SELECTOR, ".jp-NotebookPanel .jp-Cell"))
    _wait(driver, deadline, "the notebook's kernel idle (status bar)",
          lambda d: any(t.endswith(" | Idle") and not t.startswith("No Kernel")
                        for t in (e.text for e in d.find_elements(By.CSS_SELECTOR, ".jp-StatusBar-TextItem"))))
    run_menu = _wait(driver, deadline, "the Run menu",
                     lambda d: next((m for m in d.find_elements(By.CSS_SELECTOR, ".lm-MenuBar-item")
                                     if m.text.strip() == "Run"), False))

    def run_all_enabled(d):
        if not d.find_elements(By.CSS_SELECTOR, ".lm-Menu"):
            run_menu.click()
        items = d.find_elements(By.CSS_SELECTOR, '.lm-Menu li[data-command="runmenu:run-all"]')
        if items and "lm-mod-disabled" not in (items[0].get_attribute("class") or ""):
            return items[0]
        d.find_element(By.TAG_NAME, "body").send_keys(Keys.ESCAPE)  # closes the menu; try again
        return False

    _wait(driver, deadline, "Run All Cells enabled", run_all_enabled).click()

    box = _wait(driver, deadline, "the explorer drawn (sliders and mask image)", _explorer, at_most_s=240.0)
    driver.execute_script("arguments[0].scrollIntoView({block: 'start'});", box)

    # every slider shows its full name: the label's text is not cut (no ellipsis)
    wanted = _descriptions()
    sliders = box.find_elements(By.CSS_SELECTOR, ".widget-slider")
    labels = [s.find_element(By.CSS_SELECTOR, ".widget-label") for s in sliders]
    assert [label.text for label in labels] == list(wanted.values())
    for label in labels:
        scroll_w, client_w = driver.execute_script("return [arguments[0].scrollWidth, arguments[0].clientWidth];", label)
        assert client_w > 0 and scroll_w <= client_w, f"slider name {label.text!r} is cut: {scroll_w} px in {client_w} px"

    # move "radius a*" up with the arrow keys on its handle
    index = list(wanted).index("radius_a")
    slider = sliders[index]
    image = box.find_element(By.CSS_SELECTOR, ".widget-image")
    status = box.find_element(By.XPATH, ".//*[starts-with(normalize-space(text()), 'plant pixels:')]")
    handle = slider.find_element(By.CSS_SELECTOR, ".noUi-handle")
    value = lambda: float(handle.get_attribute("aria-valuenow"))  # noqa: E731
    before = dict(src=image.get_attribute("src"), pixels=driver.execute_script(PIXEL_DIGEST_JS, image),
                  value=value(), status=status.text)
    assert before["pixels"] is not None and before["status"].startswith("plant pixels:")
    n_steps = 20
    handle.click()
    for _ in range(n_steps):
        handle.send_keys(Keys.ARROW_RIGHT)
    # each arrow moves one step of 0.5; then the kernel redraws the mask
    _wait(driver, deadline, f"the slider moved {n_steps} steps from {before['value']}",
          lambda d: value() == pytest.approx(before["value"] + 0.5 * n_steps), at_most_s=30.0)

    def redrawn(d):
        src, pixels = image.get_attribute("src"), d.execute_script(PIXEL_DIGEST_JS, image)
        return src != before["src"] and pixels is not None and pixels != before["pixels"] and (src, pixels)

    _wait(driver, deadline, "the mask image redrawn", redrawn, at_most_s=60.0)
    _wait(driver, deadline, "the plant-pixel share updated",
          lambda d: status.text != before["status"] and status.text.startswith("plant pixels:"), at_most_s=30.0)
    # a wider ellipse can only take in more pixels
    share = lambda text: float(text.removeprefix("plant pixels: ").removesuffix("%"))  # noqa: E731
    assert share(status.text) > share(before["status"])

    box.screenshot(str(tmp / "explorer.png"))
    driver.save_screenshot(str(tmp / "jupyterlab.png"))
