"""The artifact stores held to the same behaviour: the local folder, and the S3 store against a
real S3-compatible server (s3rver, a separate process on 127.0.0.1); then a gateway process
that keeps its uploads in the bucket."""

import hashlib
import uuid

import pytest
from pydantic import ValidationError

from services.settings import Settings
from services.store.artifact_store import artifact_store
from services.store.artifacts import CHUNK, ArtifactNotFound, LocalArtifactStore
from services.store.ids import id_time_ms, new_id
from services.store.s3_artifacts import ArtifactStoreError, S3ArtifactStore
from tests.support.images import encode
from tests.support.processes import Gateway, S3rver, Valkey, free_port, service_env, settings_for

DATA = hashlib.sha256(b"seed").digest() * 20_000  # 640 000 bytes: several chunks


def s3_store(server: S3rver, **settings: object) -> S3ArtifactStore:
    """A store under a prefix of its own in the server's bucket, made as the services make it
    (from ``GD_*`` variables; ``settings`` overrides some)."""
    env = server.gd_env(f"t-{uuid.uuid4().hex[:10]}/") | {f"GD_{k.upper()}": str(v) for k, v in settings.items()}
    store = artifact_store(settings_for(env))
    assert isinstance(store, S3ArtifactStore)
    return store


def keys(store: S3ArtifactStore) -> list[str]:
    """The keys under the store's prefix, without it, read from the server directly."""
    listing = store.client.list_objects_v2(Bucket=store.bucket, Prefix=store.prefix)
    return [entry["Key"][len(store.prefix) :] for entry in listing.get("Contents", [])]


@pytest.fixture(params=["local", "s3"])
def store(request, tmp_path):
    if request.param == "local":
        return LocalArtifactStore(tmp_path / "artifacts")
    return s3_store(request.getfixturevalue("s3_server"))


def test_round_trip_in_chunks(store):
    job = new_id()
    store.put(job, "atlas.png", DATA)
    size, chunks = store.open(job, "atlas.png")
    parts = list(chunks)
    assert size == len(DATA) and b"".join(parts) == DATA
    assert len(parts) >= 3 and max(map(len, parts)) <= CHUNK  # streamed, never the whole file at once
    assert store.read(job, "atlas.png") == DATA
    store.put(job, "atlas.png", b"second")  # replaces
    store.put(job, "empty.json", b"")
    assert store.read(job, "atlas.png") == b"second" and store.read(job, "empty.json") == b""
    size, chunks = store.open(job, "empty.json")
    assert size == 0 and b"".join(chunks) == b""


def test_a_byte_range_is_read_without_the_rest(store):
    job = new_id()
    store.put(job, "garment.glb", DATA)
    for first, last in ((0, 9), (CHUNK - 3, CHUNK + 5), (len(DATA) - 4, None), (5, len(DATA) + 100)):
        size, chunks = store.open(job, "garment.glb", first, last)
        end = len(DATA) if last is None else min(last + 1, len(DATA))
        assert size == len(DATA) and b"".join(chunks) == DATA[first:end]


def test_missing_and_unsafe_names_are_not_found(store):
    job = new_id()
    store.put(job, "garment.glb", b"glTF")
    for job_id, name in (
        (job, "missing.png"),
        (new_id(), "garment.glb"),
        (job, "../../etc/passwd"),
        (job, "Atlas.PNG"),
        ("../x", "a.png"),
        ("not-a-job-id", "garment.glb"),
    ):
        with pytest.raises(ArtifactNotFound, match="no "):
            store.read(job_id, name)
        with pytest.raises(ArtifactNotFound):
            store.open(job_id, name)


def test_purge_deletes_the_jobs_created_before_the_cutoff(store):
    cutoff = id_time_ms(new_id())
    old = [new_id(1_700_000_000_000 + k) for k in range(3)]
    at_cutoff, young = new_id(cutoff), new_id()
    for job in old:
        store.put(job, "input_image", b"photo")
        store.put(job, "atlas.png", b"atlas")
    store.put(at_cutoff, "input_image", b"kept")
    store.put(young, "input_image", b"kept too")
    assert store.purge_before(cutoff) == 3
    for job in old:
        with pytest.raises(ArtifactNotFound):
            store.read(job, "input_image")
    assert store.read(at_cutoff, "input_image") == b"kept" and store.read(young, "input_image") == b"kept too"
    assert store.purge_before(cutoff) == 0


def test_delete_job_removes_only_that_job(store):
    gone, kept = new_id(), new_id()
    for job in (gone, kept):
        store.put(job, "input_image", b"photo")
        store.put(job, "atlas.png", b"atlas")
    store.delete_job(gone)
    for name in ("input_image", "atlas.png"):
        with pytest.raises(ArtifactNotFound):
            store.read(gone, name)
        assert store.read(kept, name)
    store.delete_job(gone)  # nothing left: fine
    with pytest.raises(ArtifactNotFound):
        store.delete_job("../etc")


def test_writable(store):
    assert store.writable()


def test_a_local_store_on_a_file_is_not_writable(tmp_path):
    (tmp_path / "file").write_bytes(b"")
    assert not LocalArtifactStore(tmp_path / "file" / "artifacts").writable()


def test_s3_keys_and_the_probe(s3_server):
    store = s3_store(s3_server)
    job = new_id()
    store.put(job, "outfit.glb", b"glTF")
    assert store.writable()
    assert keys(store) == [f"{job}/outfit.glb"]  # one prefix per job; the write probe left nothing


def test_s3_stores_that_cannot_write(s3_server):
    missing = s3_store(s3_server, s3_bucket="no-such-bucket")
    assert not missing.writable()
    job = new_id()
    with pytest.raises(ArtifactStoreError, match=f"bucket 'no-such-bucket': writing '{missing.prefix}{job}/atlas.png'"):
        missing.put(job, "atlas.png", b"atlas")
    with pytest.raises(ArtifactStoreError, match="NoSuchBucket"):
        missing.read(job, "atlas.png")
    assert not s3_store(s3_server, s3_access_key_id="nobody").writable()  # an unknown key
    nothing = f"http://127.0.0.1:{free_port()}"  # a port that nothing listens on
    assert not s3_store(s3_server, s3_endpoint_url=nothing, s3_timeout_s=1).writable()


def test_s3_purge_pages_through_many_jobs(s3_server):
    paged = s3_store(s3_server)
    store = S3ArtifactStore(paged.client, paged.bucket, paged.prefix, page_size=2)
    old = [new_id(1_700_000_000_000 + k) for k in range(5)]
    for job in old:
        store.put(job, "input_image", b"photo")
        store.put(job, "atlas.png", b"atlas")
    young = new_id()
    store.put(young, "input_image", b"kept")
    store.client.put_object(Bucket=store.bucket, Key=f"{store.prefix}notes/readme.txt", Body=b"not a job")
    assert store.purge_before(id_time_ms(young)) == 5
    assert keys(store) == [f"{young}/input_image", "notes/readme.txt"]


def test_the_settings_choose_the_store(tmp_path):
    assert isinstance(artifact_store(Settings(storage_dir=tmp_path)), LocalArtifactStore)
    chosen = artifact_store(
        Settings(
            s3_bucket="gd",
            s3_endpoint_url="http://127.0.0.1:9",
            s3_prefix="a/",
            s3_access_key_id="id",
            s3_secret_access_key="secret",
        )
    )
    assert isinstance(chosen, S3ArtifactStore) and (chosen.bucket, chosen.prefix) == ("gd", "a/")
    with pytest.raises(ValidationError, match="must be set together"):
        Settings(s3_bucket="gd", s3_access_key_id="id")
    with pytest.raises(ValidationError, match="GD_S3_PREFIX must end with '/'.*'jobs'"):
        Settings(s3_prefix="jobs")
    with pytest.raises(ValidationError, match="http\\(s\\) URL, not 'minio:9000'"):
        Settings(s3_endpoint_url="minio:9000")


def test_a_gateway_keeps_uploads_in_the_bucket(s3_server, tmp_path):
    """app.py builds its store from GD_S3_*: the upload lands in the bucket, the download and
    the readiness probe go through it."""
    valkey = Valkey(tmp_path / "valkey").start()
    prefix = f"g-{uuid.uuid4().hex[:10]}/"
    env = service_env(valkey.url(), tmp_path / "unused-local-dir", **s3_server.gd_env(prefix))
    gateway = Gateway(env, tmp_path / "gateway.log").start()
    try:
        with gateway.client("acme") as client:
            assert client.get("/readyz").json() == {"status": "ready"}
            photo = encode("JPEG", quality=90)
            job = client.post("/v1/jobs", files={"image": ("a.jpg", photo)}, data={"garment": "tshirt"}).json()
            download = client.get(f"/v1/jobs/{job['id']}/artifacts/input_image")
            assert download.status_code == 200 and download.content == photo
        store = artifact_store(settings_for(env))
        assert keys(store) == [f"{job['id']}/input_image"] and not (tmp_path / "unused-local-dir").exists()
    finally:
        gateway.stop()
        valkey.stop()


def test_a_gateway_whose_bucket_is_down_answers_503(s3_server, tmp_path):
    valkey = Valkey(tmp_path / "valkey").start()
    env = service_env(valkey.url(), tmp_path / "unused-local-dir", **s3_server.gd_env("down/"))
    env["GD_S3_ENDPOINT_URL"] = f"http://127.0.0.1:{free_port()}"  # nothing listens there
    env["GD_S3_TIMEOUT_S"] = "1"
    gateway = Gateway(env, tmp_path / "gateway.log").start()
    try:
        with gateway.client("acme") as client:
            response = client.post(
                "/v1/jobs", files={"image": ("a.jpg", encode("JPEG", quality=90))}, data={"garment": "tshirt"}
            )
            assert response.status_code == 503, response.text
            assert response.headers["content-type"] == "application/problem+json"
            assert response.json()["type"].endswith("storage-unavailable") and response.headers["retry-after"] == "5"
            assert client.get("/v1/jobs").json()["items"] == []  # nothing half-made is left
    finally:
        gateway.stop()
        valkey.stop()
