"""The walls between the parts, checked in a fresh interpreter: what importing each entry
module loads (the gateway's wall, which needs a Valkey, is in tests/services/gateway/test_config.py)."""

import subprocess
import sys

import pytest

from tests.support.processes import ROOT

LOADED = """
import importlib, sys
importlib.import_module(sys.argv[1])
print(" ".join(sorted(sys.modules)))
"""


def loaded_modules(module: str) -> set[str]:
    out = subprocess.run(
        [sys.executable, "-c", LOADED, module], cwd=ROOT, capture_output=True, text=True, timeout=120, check=True
    )
    return set(out.stdout.split())


def tops(modules: set[str]) -> set[str]:
    return {m.split(".")[0] for m in modules}


@pytest.mark.parametrize(
    "module, banned",
    [
        ("workers.tasks", {"torch", "moderngl", "bpy", "triangle", "anny", "onnx", "fastapi", "starlette"}),
        ("services.pipeline.digitize", {"fastapi", "starlette", "celery", "redis", "boto3", "pydantic_settings"}),
    ],
)
def test_an_entry_module_loads_none_of_the_banned_packages(module, banned):
    modules = loaded_modules(module)
    assert module in modules
    assert tops(modules) & banned == set()
    assert not {m for m in modules if m.startswith("services.factory")}


def test_the_check_sees_what_a_module_loads():
    """The probe itself can fail: the factory's avatar module does load numpy."""
    assert "numpy" in tops(loaded_modules("services.factory.avatar.body"))
