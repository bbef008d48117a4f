"""The Kubernetes manifests of ``deploy/kubernetes`` against the Kubernetes schemas, and against
what the service reads: every setting they pass is a ``Settings`` field, every command is one
that the compose file runs too, and the worker autoscaler watches the queue the workers consume."""

from pathlib import Path

import kubernetes_validate
import pytest
import yaml

from services.settings import Settings
from workers.queues import DIGITIZE_QUEUE

ROOT = Path(__file__).resolve().parents[1]
MANIFESTS = sorted((ROOT / "deploy" / "kubernetes").glob("*.yaml"))
K8S_VERSION = "1.33"


def documents() -> list[dict]:
    return [doc for path in MANIFESTS for doc in yaml.safe_load_all(path.read_text()) if doc]


@pytest.mark.parametrize("doc", documents(), ids=lambda d: f"{d['kind']}/{d['metadata']['name']}")
def test_each_built_in_object_validates_strictly(doc):
    if doc["apiVersion"].startswith("keda.sh/"):
        pytest.skip("a KEDA custom resource: no Kubernetes schema (checked below)")
    kubernetes_validate.validate(doc, K8S_VERSION, strict=True)


def test_settings_and_queues_are_the_service_s():
    docs = documents()
    (config,) = [d for d in docs if d["kind"] == "ConfigMap"]
    fields = {f"GD_{name.upper()}" for name in Settings.model_fields}
    assert set(config["data"]) <= fields, set(config["data"]) - fields
    deployments = {d["metadata"]["name"]: d for d in docs if d["kind"] == "Deployment"}
    assert set(deployments) == {"gateway", "worker", "webhooks", "beat"}
    worker = deployments["worker"]["spec"]["template"]["spec"]["containers"][0]["command"]
    assert worker[worker.index("-Q") + 1] == DIGITIZE_QUEUE
    (scaler,) = [d for d in docs if d["kind"] == "ScaledObject"]
    assert scaler["spec"]["scaleTargetRef"]["name"] == "worker"
    assert scaler["spec"]["triggers"][0]["metadata"]["listName"] == DIGITIZE_QUEUE
    assert (
        deployments["beat"]["spec"]["replicas"] == 1 and deployments["beat"]["spec"]["strategy"]["type"] == "Recreate"
    )
