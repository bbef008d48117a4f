"""The dashboard in headless Chromium (Playwright, Debian's ``chromium``): log in with the
admin key, watch a job in the table go from queued to its end as a worker starts, open its
page with the images, the 3D view and the webhook log, and take a screenshot of it (into
``DASHBOARD_SCREENSHOT`` when set: ``docs/images/dashboard.png`` is made so).

With the landmark model (``models/landmarks.onnx``, or ``GD_LANDMARK_MODEL``) the job
succeeds; without it, it fails with ``model-missing``, which its page shows instead."""

import io
import os
from pathlib import Path

import pytest
from PIL import Image

from tests.support.processes import KEYS, ROOT, Gateway, Valkey, Worker, service_env, wait_for_status
from tests.support.receiver import Receiver

CHROMIUM = Path("/usr/bin/chromium")
MODEL = Path(os.environ.get("GD_LANDMARK_MODEL") or ROOT / "models" / "landmarks.onnx")
SCREENSHOT = os.environ.get("DASHBOARD_SCREENSHOT")
PHOTO = ROOT / "services" / "demo" / "photo.jpg"
END = {"succeeded", "failed", "canceled"}
pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists(), reason="Debian's chromium is not installed (make setup installs it)"
)
sync_api = pytest.importorskip("playwright.sync_api")


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    valkey = Valkey(tmp_path_factory.mktemp("valkey-dashboard")).start()
    yield service_env(
        valkey.url(),
        tmp_path_factory.mktemp("artifacts"),
        GD_LANDMARK_MODEL=str(MODEL),
        GD_WEBHOOK_ALLOW_NETWORKS="127.0.0.0/8",
        GD_WEBHOOK_RETRY_BASE_S="0.5",
        GD_WEBHOOK_SCAN_INTERVAL_S="0.5",
    )
    valkey.stop()


@pytest.fixture(scope="module")
def gateway(env, tmp_path_factory):
    server = Gateway(env, tmp_path_factory.mktemp("gateway") / "gateway.log").start()
    yield server
    server.stop()


@pytest.fixture(scope="module")
def worker(env, gateway, tmp_path_factory):
    """Started only when a test asks for it, so that the table first shows a queued job."""
    process = Worker(env, tmp_path_factory.mktemp("worker") / "worker.log", "digitize,webhooks", beat=True).start()
    yield process
    process.stop()


@pytest.fixture(scope="module")
def webhook_endpoint():
    """Down for the first attempt, then up: the job's delivery log shows a retry."""
    with Receiver() as endpoint:
        endpoint.answers.append((503, {}))
        yield endpoint


@pytest.fixture(scope="module")
def job(gateway, webhook_endpoint) -> dict:
    """The demo photo, submitted by tenant acme before any worker runs."""
    with gateway.client("acme") as client:
        response = client.post(
            "/v1/jobs",
            files={"image": ("photo.jpg", PHOTO.read_bytes(), "image/jpeg")},
            data={"garment": "auto", "webhook_url": webhook_endpoint.url(), "metadata": '{"sku": "TS-1042"}'},
        )
    assert response.status_code == 202, response.text
    return response.json()


@pytest.fixture(scope="module")
def browser():
    with sync_api.sync_playwright() as playwright:
        # SwiftShader: WebGL without a GPU, for model-viewer.
        chromium = playwright.chromium.launch(
            executable_path=str(CHROMIUM), args=["--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
        )
        yield chromium
        chromium.close()


@pytest.fixture
def page(browser):
    """A fresh tab; ``page.problems`` collects console errors and uncaught exceptions."""
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    tab = context.new_page()
    tab.problems = []
    tab.on("console", lambda message: message.type == "error" and tab.problems.append(message.text))
    tab.on("pageerror", lambda error: tab.problems.append(str(error)))
    yield tab
    context.close()


def log_in(page, gateway, key: str) -> None:
    page.goto(gateway.base_url + "/admin")
    page.fill("#login input[name=key]", key)
    page.click("#login button[type=submit]")


def row(page, job_id: str):
    return page.locator(f'#jobs tr[data-job-id="{job_id}"]')


def test_a_tenant_key_does_not_open_the_dashboard(page, gateway):
    log_in(page, gateway, KEYS["acme"])
    sync_api.expect(page.locator("#login-error")).to_have_text("This key is not an admin key.")
    assert page.locator("#app").is_hidden()


def test_the_table_follows_a_job_from_queued_to_its_end(page, gateway, job, request):
    log_in(page, gateway, KEYS["ops"])
    sync_api.expect(row(page, job["id"])).to_have_attribute("data-status", "queued", timeout=10_000)
    sync_api.expect(page.locator("#workers")).to_contain_text("No worker heartbeat")
    sync_api.expect(page.locator('#queues dd[data-name="digitize waiting"]')).to_have_text("1")

    worker = request.getfixturevalue("worker")  # the table polls: no reload from here on
    sync_api.expect(page.locator("#workers tr[data-worker]")).to_have_count(1, timeout=10_000)
    expected = "succeeded" if MODEL.exists() else "failed"
    sync_api.expect(row(page, job["id"])).to_have_attribute("data-status", expected, timeout=120_000)
    if not MODEL.exists():
        sync_api.expect(row(page, job["id"])).to_contain_text("model-missing")
    assert worker.running()

    page.select_option("#filters select[name=status]", "canceled")
    sync_api.expect(row(page, job["id"])).to_have_count(0)
    page.select_option("#filters select[name=status]", expected)
    sync_api.expect(row(page, job["id"])).to_have_count(1)
    assert page.problems == []


@pytest.mark.skipif(not MODEL.exists(), reason=f"the landmark model {MODEL} does not exist yet")
def test_the_job_page_shows_images_3d_view_and_webhooks(page, gateway, job, worker, tmp_path):
    with gateway.client("acme") as client:
        done = wait_for_status(client, job["id"], END, timeout=120)
    assert done["status"] == "succeeded", done["error"]
    log_in(page, gateway, KEYS["ops"])
    row(page, job["id"]).locator("a").click()
    page.wait_for_url(f"**/admin/jobs/{job['id']}")
    sync_api.expect(page.locator("#app")).to_have_attribute("data-status", "succeeded")
    garments = done["result"]["garments"]
    models = page.locator("#models button")
    sync_api.expect(models).to_have_count(len(garments) + 1)  # each garment, and the outfit
    viewer = page.locator("#viewer")
    first = models.first.get_attribute("value")
    assert first == f"{garments[0]}_garment.glb"
    sync_api.expect(viewer).to_have_attribute("data-loaded", first, timeout=30_000)
    for name in ("input_image", "overlay.png", *(f"{garment}_atlas.png" for garment in garments)):
        image = page.locator(f'#images img[data-artifact="{name}"]')
        page.wait_for_function("img => img.complete && img.naturalWidth > 0", arg=image.element_handle())
    assert page.locator("#timings tr").count() >= 6 and page.locator("#quality tr").count() >= 2
    # The first attempt met the 503, the retry got through.
    sync_api.expect(page.locator("#webhook-summary")).to_contain_text("delivered", timeout=30_000)
    sync_api.expect(page.locator("#webhook tr[data-attempt]")).to_have_count(2)

    page.click('#models button[value="outfit.glb"]')
    sync_api.expect(viewer).to_have_attribute("data-loaded", "outfit.glb", timeout=30_000)
    assert page.evaluate("() => document.getElementById('viewer').loaded") is True
    assert page.problems == []
    models.first.click()
    sync_api.expect(viewer).to_have_attribute("data-loaded", first, timeout=30_000)
    page.wait_for_timeout(1000)  # model-viewer's progress bar fades out
    screenshot = Path(SCREENSHOT) if SCREENSHOT else tmp_path / "dashboard.png"
    page.screenshot(path=str(screenshot), full_page=True)
    assert screenshot.stat().st_size > 0


@pytest.fixture(scope="module")
def blank_job(gateway, webhook_endpoint) -> dict:
    """A plain grey photo: no garment in it."""
    blank = Image.new("RGB", (384, 512), (128, 128, 128))
    buffer = io.BytesIO()
    blank.save(buffer, format="JPEG")
    with gateway.client("acme") as client:
        response = client.post(
            "/v1/jobs",
            files={"image": ("blank.jpg", buffer.getvalue(), "image/jpeg")},
            data={"garment": "auto", "webhook_url": webhook_endpoint.url()},
        )
    assert response.status_code == 202, response.text
    return response.json()


def test_the_job_page_shows_why_a_job_failed(page, gateway, blank_job, worker):
    with gateway.client("acme") as client:
        done = wait_for_status(client, blank_job["id"], END, timeout=60)
    assert done["status"] == "failed"
    expected = "no-garment" if MODEL.exists() else "model-missing"
    log_in(page, gateway, KEYS["ops"])
    # The key is kept once the gateway has accepted it: leaving before would lose it.
    sync_api.expect(page.locator("#app")).to_be_visible()
    page.goto(f"{gateway.base_url}/admin/jobs/{blank_job['id']}")  # the key stays in the tab's session
    sync_api.expect(page.locator("#app")).to_have_attribute("data-status", "failed")
    sync_api.expect(page.locator("#error-code")).to_have_text(expected)
    sync_api.expect(page.locator("#error-detail")).to_have_text(done["error"]["detail"])
    sync_api.expect(page.locator('#images img[data-artifact="input_image"]')).to_have_count(1)
    assert page.locator("#viewer-card").is_hidden()
    sync_api.expect(page.locator("#webhook-summary")).to_contain_text("job.failed: delivered", timeout=30_000)
    assert page.problems == []


def test_an_operator_searches_redelivers_and_retries(page, gateway, job, blank_job, worker):
    with gateway.client("acme") as client:
        for job_id in (job["id"], blank_job["id"]):
            wait_for_status(client, job_id, END, timeout=120)
    log_in(page, gateway, KEYS["ops"])
    page.fill("#filters input[name=search]", "TS-1042")
    page.press("#filters input[name=search]", "Enter")
    sync_api.expect(row(page, job["id"])).to_have_count(1)
    sync_api.expect(row(page, blank_job["id"])).to_have_count(0)
    page.fill("#filters input[name=search]", "sku:nothing-like-it")
    page.press("#filters input[name=search]", "Enter")
    sync_api.expect(row(page, job["id"])).to_have_count(0)

    page.goto(f"{gateway.base_url}/admin/jobs/{job['id']}")
    if MODEL.exists():  # a succeeded job: its figures with a verdict each where one applies
        sync_api.expect(page.locator('#quality tr[data-figure="landmark_confidence_mean"]').first).to_be_visible()
        verdicts = page.locator("#quality tr[data-verdict]").evaluate_all("rows => rows.map(r => r.dataset.verdict)")
        assert verdicts and set(verdicts) <= {"good", "doubtful", "bad"}
    sync_api.expect(page.locator("#webhook-summary")).to_contain_text("delivered", timeout=30_000)
    attempts = page.locator("#webhook tr[data-attempt]").count()
    assert page.locator("#cancel").is_hidden() and page.locator("#retry").is_hidden() == (MODEL.exists())
    page.click("#redeliver")
    sync_api.expect(page.locator("#webhook tr[data-attempt]")).to_have_count(attempts + 1, timeout=30_000)
    sync_api.expect(page.locator("#webhook-summary")).to_contain_text("delivered")

    page.goto(f"{gateway.base_url}/admin/jobs/{blank_job['id']}")
    sync_api.expect(page.locator("#retry")).to_be_visible()
    page.click("#retry")
    page.wait_for_url(lambda url: blank_job["id"] not in url)
    sync_api.expect(page.locator("#facts")).to_contain_text(blank_job["id"])  # Retry of
    sync_api.expect(page.locator("#app")).to_have_attribute("data-status", "failed", timeout=60_000)
    assert page.problems == []


def test_batches_are_listed_with_their_progress_and_export(page, gateway, worker, tmp_path):
    manifest = {"items": [{"sku": f"SKU-{i}", "image_url": f"http://127.0.0.1:9/{i}.jpg"} for i in range(2)]}
    manifest["items"].append({"sku": "SKU-BAD", "image_url": "http://10.0.0.1/x.jpg"})
    with gateway.client("acme") as client:
        batch = client.post("/v1/batches", json=manifest).json()
    log_in(page, gateway, KEYS["ops"])
    listed = page.locator(f'#batches tr[data-batch-id="{batch["id"]}"]')
    sync_api.expect(listed).to_have_attribute("data-done", "true", timeout=60_000)
    sync_api.expect(listed).to_contain_text("failed 2, rejected 1")
    listed.locator("a").click()
    sync_api.expect(page.locator("#batch-percent")).to_have_text("100 % · done", timeout=10_000)
    sync_api.expect(page.locator('#counts dd[data-name="failed"]')).to_have_text("2")
    item = page.locator('#items tr[data-sku="SKU-0"]')
    sync_api.expect(item).to_contain_text("failed")
    sync_api.expect(page.locator('#items tr[data-sku="SKU-BAD"]')).to_contain_text("image_url")
    with page.expect_download() as download:
        page.click("#export-csv")
    saved = tmp_path / "batch.csv"
    download.value.save_as(saved)
    lines = saved.read_text().splitlines()
    assert lines[0].startswith("sku,job_id,status") and len(lines) == 4 and "image-unreachable" in lines[1]
    item.locator("a").click()
    sync_api.expect(page.locator("#job-status")).to_contain_text("failed", timeout=10_000)
    assert page.problems == []


def test_the_api_docs_render_without_the_internet(page, gateway):
    """This machine reaches no CDN: Swagger UI and ReDoc render from the gateway's own assets."""
    page.goto(gateway.base_url + "/docs")
    sync_api.expect(page.locator("#operations-jobs-createJob")).to_be_visible(timeout=30_000)
    page.goto(gateway.base_url + "/redoc")
    sync_api.expect(page.get_by_text("Garment digitizer").first).to_be_visible(timeout=30_000)
    sync_api.expect(page.locator("#operation\\/createJob")).to_have_count(1, timeout=30_000)


def test_a_stopped_worker_leaves_the_overview(gateway, worker):
    with gateway.client("ops") as admin:
        assert [w["queues"] for w in admin.get("/v1/admin/overview").json()["workers"]] == [["digitize", "webhooks"]]
        worker.stop()  # a warm shutdown: the heartbeat says goodbye
        assert admin.get("/v1/admin/overview").json()["workers"] == []
