"""The whole service with the real pipeline: HTTP in, a Celery worker running the landmark
network, artifacts out. Needs the landmark model (``make train-landmarks``)."""

import io
import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from services.factory.synth.dataset import sample_paths
from services.store.artifact_store import artifact_store
from tests.support.gltf_validator import validate
from tests.support.processes import ROOT, wait_for_status, wait_until

MODEL = Path(os.environ.get("GD_LANDMARK_MODEL") or ROOT / "models" / "landmarks.onnx")
pytestmark = pytest.mark.skipif(
    not MODEL.exists(), reason=f"the landmark model {MODEL} does not exist yet (make train-landmarks writes it)"
)


@pytest.fixture(scope="module")
def stack(stack_factory):
    return stack_factory(GD_LANDMARK_MODEL=str(MODEL))


@pytest.fixture(scope="module")
def photo(photos) -> bytes:
    """A synthetic on-model catalog photo (JPEG) of the shared test fixture."""
    return sample_paths(photos.dir, photos.records[0].index)["image"].read_bytes()


def submit(client, photo: bytes) -> dict:
    response = client.post(
        "/v1/jobs",
        files={"image": ("photo.jpg", photo, "image/jpeg")},
        data={"garment": "auto", "metadata": json.dumps({"sku": "E2E-1"})},
    )
    assert response.status_code == 202, response.text
    return response.json()


def test_photo_to_atlas_and_glb(stack, photo, tmp_path):
    with stack.gateway.client() as client:
        job = submit(client, photo)
        done = wait_for_status(client, job["id"], {"succeeded", "failed", "canceled"}, timeout=180)
        assert done["status"] == "succeeded", done["error"]
        assert done["progress"] == 1.0 and done["stage"] is None and done["attempts"] == 1
        assert set(done["result"]["timings_ms"]) >= {"decode", "landmarks", "transfer", "inpaint", "export", "store"}
        names = {a["name"] for a in done["artifacts"]}
        assert names >= {
            "input_image",
            "atlas.png",
            "garment.glb",
            "outfit.glb",
            "landmarks.json",
            "overlay.png",
            "segmentation.png",
            "result.json",
        }
        atlas = client.get(f"/v1/jobs/{job['id']}/artifacts/atlas.png")
        assert atlas.status_code == 200 and atlas.headers["content-type"] == "image/png"
        assert Image.open(io.BytesIO(atlas.content)).size == (1024, 1024)
        glbs = {}
        for name in ("garment.glb", "outfit.glb"):
            response = client.get(f"/v1/jobs/{job['id']}/artifacts/{name}")
            assert response.headers["content-type"] == "model/gltf-binary" and response.content[:4] == b"glTF"
            glbs[name] = tmp_path / name
            glbs[name].write_bytes(response.content)
        marks = client.get(f"/v1/jobs/{job['id']}/artifacts/landmarks.json").json()
        assert set(marks) == set(done["result"]["garments"])
    assert all(report["numErrors"] == 0 for report in validate(*glbs.values()))


def test_with_a_back_view(stack, photos):
    # Photos of the fixture that show a T-shirt (the first one shows only trousers).
    with_tshirt = [r.index for r in photos.records if "tshirt" in r.garments]
    photo, back = (sample_paths(photos.dir, i)["image"].read_bytes() for i in with_tshirt[:2])
    with stack.gateway.client() as client:
        response = client.post(
            "/v1/jobs",
            files={"image": ("front.jpg", photo), "back_image": ("back.jpg", back)},
            data={"garment": "tshirt", "atlas_size": "256", "inpaint": "ring", "body": "male_heavy"},
        )
        assert response.status_code == 202, response.text
        assert {a["name"] for a in response.json()["artifacts"]} == {"input_image", "input_back_image"}
        done = wait_for_status(client, response.json()["id"], {"succeeded", "failed", "canceled"}, timeout=180)
        atlas = client.get(f"/v1/jobs/{done['id']}/artifacts/atlas.png").content
    assert done["status"] == "succeeded", done["error"]
    assert done["result"]["garments"] == ["tshirt"]
    # The job's options reached the pipeline.
    assert Image.open(io.BytesIO(atlas)).size == (256, 256) and done["result"]["inpainting"] == {"tshirt": "ring"}


def test_a_photo_with_no_garment_fails_with_the_reason(stack):
    """An empty studio backdrop: the job fails as ``no-garment`` and the worker goes on."""
    rng = np.random.default_rng(0)
    backdrop = np.clip(rng.normal(235, 4, (512, 384, 3)), 0, 255).astype(np.uint8)
    buffer = io.BytesIO()
    Image.fromarray(backdrop).save(buffer, "JPEG", quality=90)
    with stack.gateway.client() as client:
        done = wait_for_status(
            client, submit(client, buffer.getvalue())["id"], {"succeeded", "failed", "canceled"}, timeout=120
        )
    assert done["status"] == "failed" and done["error"]["code"] == "no-garment", done
    assert done["error"]["detail"] == "no top or bottom found in the photo"


def test_the_soft_time_limit_fails_the_job(stack_factory, photo):
    # A limit far below the pipeline's time (about 0.5 s for this photo), so the job is stopped.
    slow = stack_factory(GD_LANDMARK_MODEL=str(MODEL), GD_TASK_SOFT_TIME_LIMIT_S="0.2", GD_TASK_TIME_LIMIT_S="60")
    with slow.gateway.client() as client:
        done = wait_for_status(client, submit(client, photo)["id"], {"succeeded", "failed", "canceled"}, timeout=120)
    assert done["status"] == "failed" and done["error"] == {
        "code": "timeout",
        "detail": "the job took longer than 0.2 s",
    }


def test_a_worker_killed_mid_job_is_replaced_and_the_job_succeeds(stack, photo):
    with stack.gateway.client() as client:
        job = submit(client, photo)
        wait_for_status(client, job["id"], {"running"}, timeout=60)
        (child,) = stack.worker.children()
        os.kill(child, signal.SIGKILL)
        done = wait_for_status(client, job["id"], {"succeeded", "failed", "canceled"}, timeout=180)
    assert done["status"] == "succeeded", done["error"]
    assert done["attempts"] == 2
    wait_until(lambda: stack.worker.children() and stack.worker.children() != [child], 30, "a new pool process")


def test_a_job_that_kills_its_worker_three_times_fails(stack, photo):
    with stack.gateway.client() as client:
        job_id = submit(client, photo)["id"]
        for attempt in (1, 2, 3):
            wait_until(
                lambda attempt=attempt: (lambda j: j["status"] == "running" and j["attempts"] == attempt)(
                    client.get(f"/v1/jobs/{job_id}").json()
                ),
                60,
                f"attempt {attempt} to run",
            )
            (child,) = stack.worker.children()
            os.kill(child, signal.SIGKILL)
        done = wait_for_status(client, job_id, {"succeeded", "failed", "canceled"}, timeout=60)
    assert done["status"] == "failed" and done["attempts"] == 3
    assert done["error"]["code"] == "worker-lost" and "started 3 times" in done["error"]["detail"]


def test_cancel_a_running_job(stack, photo):
    with stack.gateway.client() as client:
        job = submit(client, photo)
        wait_for_status(client, job["id"], {"running"}, timeout=60)
        response = client.post(f"/v1/jobs/{job['id']}/cancel")
        assert response.status_code == 202 and response.json()["cancel_requested"]
        done = wait_for_status(client, job["id"], {"succeeded", "failed", "canceled"}, timeout=120)
    assert done["status"] == "canceled" and done["finished_at"] is not None
    assert {a["name"] for a in done["artifacts"]} == {"input_image"}


def test_artifacts_in_an_s3_bucket(stack_factory, s3_server, photo):
    """Gateway and worker with GD_S3_*: the worker reads the photo from the bucket and writes
    its outputs there, the gateway serves them from there."""
    prefix = "e2e/"
    s3 = stack_factory(GD_LANDMARK_MODEL=str(MODEL), **s3_server.gd_env(prefix))
    with s3.gateway.client() as client:
        job = submit(client, photo)
        done = wait_for_status(client, job["id"], {"succeeded", "failed", "canceled"}, timeout=180)
        assert done["status"] == "succeeded", done["error"]
        glb = client.get(f"/v1/jobs/{job['id']}/artifacts/garment.glb")
        assert glb.status_code == 200 and glb.content[:4] == b"glTF"
    store = artifact_store(s3.settings)
    listing = store.client.list_objects_v2(Bucket=store.bucket, Prefix=f"{prefix}{job['id']}/")
    stored = {entry["Key"].rsplit("/", 1)[1] for entry in listing["Contents"]}
    assert stored == {a["name"] for a in done["artifacts"]} and not Path(s3.env["GD_STORAGE_DIR"]).exists()
