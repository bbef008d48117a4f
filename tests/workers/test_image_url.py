"""Photos by URL through the real service: the worker fetches the photo from a file server on
127.0.0.1 through the webhooks' address guard, keeps it as ``input_image`` and digitizes it; a
missing, oversized, non-image or truncated photo fails the job with its own code; the gateway
refuses a URL the guard refuses."""

import csv
import functools
import io
import threading
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer

import pytest

from services.factory.synth.dataset import sample_paths
from services.pipeline.digitize import MODELS
from tests.support.images import jpeg_claiming
from tests.support.processes import wait_until

END = {"succeeded", "failed", "canceled"}


@pytest.fixture(scope="module")
def stack(stack_factory):
    return stack_factory(
        GD_LANDMARK_MODEL=str(MODELS / "landmarks.onnx"),
        GD_WEBHOOK_ALLOW_NETWORKS="127.0.0.0/8",
        GD_MAX_BODY_BYTES="400000",
    )


@pytest.fixture(scope="module")
def files(photos, tmp_path_factory):
    """A quiet file server on 127.0.0.1 with a photo, a text file and a file over the limit."""
    root = tmp_path_factory.mktemp("cdn")
    (root / "photo.jpg").write_bytes(sample_paths(photos.dir, photos.records[0].index)["image"].read_bytes())
    (root / "notes.txt").write_text("not a photo\n" * 10)
    (root / "huge.jpg").write_bytes(b"\xff\xd8\xff" + b"\0" * 500_000)
    (root / "lying.jpg").write_bytes(jpeg_claiming(6000, 6000))

    class Quiet(SimpleHTTPRequestHandler):
        def log_message(self, *args: object) -> None:
            pass

    server = ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=str(root)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()


def run(client, url: str, **fields: str) -> dict:
    response = client.post("/v1/jobs", data={"image_url": url, "garment": "auto", **fields})
    assert response.status_code == 202, response.text
    job_id = response.json()["id"]
    return wait_until(
        lambda: (job := client.get(f"/v1/jobs/{job_id}").json())["status"] in END and job, 120, "the job to end"
    )


@pytest.mark.skipif(not (MODELS / "landmarks.onnx").exists(), reason="models/landmarks.onnx is not built yet")
def test_a_photo_by_url_is_fetched_kept_and_digitized(stack, files):
    with stack.gateway.client() as client:
        done = run(client, f"{files}/photo.jpg")
        assert done["status"] == "succeeded", done["error"]
        assert done["image_url"] == f"{files}/photo.jpg"
        names = {a["name"] for a in done["artifacts"]}
        assert {"input_image", "atlas.png", "garment.glb"} <= names
        photo = client.get(f"/v1/jobs/{done['id']}/artifacts/input_image")
        assert photo.status_code == 200 and photo.headers["content-type"] == "image/jpeg"
        with_back = run(client, f"{files}/photo.jpg", back_image_url=f"{files}/photo.jpg")
        assert with_back["status"] == "succeeded" and with_back["back_image_url"] == f"{files}/photo.jpg"
        assert "input_back_image" in {a["name"] for a in with_back["artifacts"]}
        gone = run(client, f"{files}/photo.jpg", back_image_url=f"{files}/missing.jpg")
        assert gone["error"]["code"] == "image-unreachable" and "back_image_url" in gone["error"]["detail"]


@pytest.mark.skipif(not (MODELS / "landmarks.onnx").exists(), reason="models/landmarks.onnx is not built yet")
def test_bad_urls_fail_the_job_with_their_own_code(stack, files):
    with stack.gateway.client() as client:
        for path, code in (
            ("missing.jpg", "image-unreachable"),
            ("huge.jpg", "image-too-large"),
            ("notes.txt", "unsupported-image-format"),
            ("lying.jpg", "unreadable-image"),
        ):
            done = run(client, f"{files}/{path}")
            assert done["status"] == "failed" and done["error"]["code"] == code, (path, done["error"])
        assert "6000x6000 JPEG whose data is truncated" in done["error"]["detail"]
        refused = client.post("/v1/jobs", data={"image_url": "http://10.0.0.1/photo.jpg"})
        assert refused.status_code == 422 and refused.json()["type"].endswith(":image-url-not-allowed")
        back = client.post(
            "/v1/jobs", data={"image_url": f"{files}/photo.jpg", "back_image_url": "http://10.0.0.1/b.jpg"}
        )
        assert back.status_code == 422 and back.json()["type"].endswith(":back-image-url-not-allowed")
        both = client.post("/v1/jobs", data={"image_url": f"{files}/photo.jpg"}, files={"image": ("a.jpg", b"x")})
        assert both.status_code == 422 and "one of them" in both.json()["detail"]
        assert client.post("/v1/jobs", data={"garment": "auto"}).status_code == 422


@pytest.mark.skipif(not (MODELS / "landmarks.onnx").exists(), reason="models/landmarks.onnx is not built yet")
def test_a_batch_of_skus_runs_to_the_end_with_a_bad_item_reported(stack, files):
    manifest = {
        "items": [
            {"sku": "TS-1", "image_url": f"{files}/photo.jpg"},
            {
                "sku": "TS-2",
                "image_url": f"{files}/photo.jpg",
                "back_image_url": f"{files}/photo.jpg",
                "garment": "top",
                "metadata": {"season": "SS27"},
            },
            {"sku": "BAD", "image_url": "http://10.0.0.1/photo.jpg"},
            {"sku": "GONE", "image_url": f"{files}/missing.jpg"},
        ]
    }
    with stack.gateway.client() as client:
        created = client.post("/v1/batches", json=manifest, headers={"Idempotency-Key": "season-ss27"})
        assert created.status_code == 202, created.text
        batch = created.json()
        assert created.headers["location"] == f"/v1/batches/{batch['id']}" and batch["count"] == 4
        bad = next(i for i in batch["items"] if i["sku"] == "BAD")
        assert bad["job_id"] is None and "image_url" in bad["error"]
        again = client.post("/v1/batches", json=manifest, headers={"Idempotency-Key": "season-ss27"})
        assert again.json()["id"] == batch["id"] and again.headers["idempotent-replayed"] == "true"

        def finished():
            view = client.get(f"/v1/batches/{batch['id']}").json()
            return view if view["done"] else None

        done = wait_until(finished, 180, "the batch to end")
        assert done["progress"] == 1.0
        assert done["counts"] == {"succeeded": 2, "failed": 1, "rejected": 1}, done["counts"]
        job = client.get(f"/v1/jobs/{done['items'][1]['job_id']}").json()
        assert job["metadata"] == {"season": "SS27", "sku": "TS-2"} and job["garment"] == "top"
        assert "input_back_image" in {a["name"] for a in job["artifacts"]}
        export = client.get(f"/v1/batches/{batch['id']}/results").json()
        assert export["done"] and [r["status"] for r in export["items"]] == [
            "succeeded",
            "succeeded",
            "rejected",
            "failed",
        ]
        first = export["items"][0]
        assert (
            first["artifacts"]["atlas.png"] == f"{stack.gateway.base_url}/v1/jobs/{first['job_id']}/artifacts/atlas.png"
        )
        assert first["quality"] and export["items"][3]["error_code"] == "image-unreachable"
        sheet = client.get(f"/v1/batches/{batch['id']}/results", params={"format": "csv"})
        assert (
            sheet.headers["content-type"].startswith("text/csv")
            and "attachment" in sheet.headers["content-disposition"]
        )
        rows = list(csv.DictReader(io.StringIO(sheet.text)))
        assert [r["sku"] for r in rows] == ["TS-1", "TS-2", "BAD", "GONE"] and rows[0]["atlas"] == first["artifacts"][
            "atlas.png"
        ]
        page = client.get(f"/v1/batches/{batch['id']}", params={"limit": 3}).json()
        assert len(page["items"]) == 3 and page["next_cursor"] == "3"
        assert [b["id"] for b in client.get("/v1/batches").json()["items"]][0] == batch["id"]
    with stack.gateway.client("globex") as other:
        assert other.get(f"/v1/batches/{batch['id']}").status_code == 404
