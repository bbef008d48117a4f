"""The Kubernetes manifests of ``deploy/kubernetes`` against the Kubernetes schemas, and against
what the service reads: every setting they pass is a ``Settings`` field, every command is one
that the compose file runs too, and the worker autoscaler watches the queue the workers consume."""

import os
from pathlib import Path

import kubernetes_validate
import pytest
import yaml

from services.settings import Settings
from workers.queues import DIGITIZE_QUEUE, PRIORITY_STEPS, queue_lists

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
    lists = queue_lists(DIGITIZE_QUEUE)
    watched = {PRIORITY_STEPS[lists.index(t["metadata"]["listName"])] for t in scaler["spec"]["triggers"]}
    assert watched == set(PRIORITY_STEPS)  # single jobs and batch jobs, within a fair share and past it
    assert (
        deployments["beat"]["spec"]["replicas"] == 1 and deployments["beat"]["spec"]["strategy"]["type"] == "Recreate"
    )


def compose() -> dict:
    """The compose file with its YAML anchors and merge keys resolved."""
    return yaml.safe_load((ROOT / "docker-compose.yml").read_text())


def test_the_compose_file_follows_the_compose_specification():
    import json

    from compose_spec import PyCompose

    assert PyCompose.from_json(json.dumps(compose())).service_names() == list(compose()["services"])


def interpolate(value: str, example: dict[str, str]) -> str:
    """``${NAME:?message}`` and ``${NAME:-default}`` as compose expands them, from ``example``."""
    import re

    def one(match: re.Match) -> str:
        name, op, rest = match.group(1), match.group(2), match.group(3)
        if name in example:
            return example[name]
        if op == ":-":
            return rest
        raise AssertionError(f"{name} is required by the compose file and missing from .env.example")

    return re.sub(r"\$\{(\w+)(:[-?])?([^}]*)\}", one, value)


def test_the_services_settings_and_commands_are_the_service_s(monkeypatch):
    """Each service of ours: its environment (filled as from ``.env.example``) is valid
    ``Settings``, and the module its command starts exists."""
    import importlib

    example = {
        k: v or "example"
        for k, _, v in (line.partition("=") for line in (ROOT / ".env.example").read_text().splitlines())
        if k and not k.startswith("#")
    }
    services = compose()["services"]
    ours = {name: s for name, s in services.items() if s.get("image") == "garment-digitizer:latest"}
    assert set(ours) == {"gateway", "worker", "beat"}
    for name, service in ours.items():
        env = {k: interpolate(str(v), example) for k, v in service["environment"].items()}
        for key in list(os.environ):
            if key.startswith("GD_"):
                monkeypatch.delenv(key)
        Settings(**{k[3:].lower(): v for k, v in env.items()})
        command = service["command"]
        target = command[command.index("--factory") + 1] if "--factory" in command else command[command.index("-A") + 1]
        importlib.import_module(target.split(":")[0])
        assert set(env) <= {f"GD_{f.upper()}" for f in Settings.model_fields}, name
