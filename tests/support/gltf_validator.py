"""The Khronos glTF validator (npm ``gltf-validator``, installed by ``make setup``)."""

import json
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def validate(*paths: Path) -> list[dict]:
    """One report ``{path, numErrors, numWarnings, errors}`` per GLB file."""
    proc = subprocess.run(
        ["node", str(ROOT / "tools" / "validate_gltf.mjs"), *map(str, paths)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    reports = [json.loads(line) for line in proc.stdout.splitlines()]
    assert len(reports) == len(paths), proc.stderr
    return reports
