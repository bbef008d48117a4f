"""Drape a garment on the avatar with Blender's cloth simulation (run as a subprocess).

Blender needs its own virtualenv (Python 3.11, numpy < 2), ``BLENDER_PYTHON`` points at
its interpreter (default ``.venv-blender/bin/python``).
"""

import os
import shutil
import subprocess
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[3]
SCRIPT = Path(__file__).with_name("blender_cloth.py")


@dataclass(frozen=True)
class Schedule:
    """Frame counts (24 fps) of the simulation phases."""

    sew: int = 40
    settle: int = 40
    morph: int = 48
    final: int = 24


@dataclass(frozen=True)
class Fabric:
    """Cloth material in Blender's units; ``mass`` is per vertex."""

    mass: float = 0.03
    tension: float = 40.0
    shear: float = 8.0
    bending: float = 1.0
    quality: int = 8
    sewing_force: float = 0.0  # 0: unbounded


def blender_python() -> str:
    return os.environ.get("BLENDER_PYTHON", str(ROOT / ".venv-blender" / "bin" / "python"))


def drape(
    bodies: np.ndarray,
    body_faces: np.ndarray,
    garment: np.ndarray,
    rest: np.ndarray,
    faces: np.ndarray,
    seams: np.ndarray,
    shrink: np.ndarray,
    schedule: Schedule,
    fabric: Fabric = Fabric(),
) -> tuple[np.ndarray, float]:
    """Simulate and return the garment after settling on each body key.

    Parameters
    ----------
    bodies : (k, nb, 3) float
      Body shapes to pass through (same topology); the cloth settles on each in turn.
    garment, rest : (n, 3) float
      Initial positions and rest shape (flat pattern).
    shrink : (n,) float
      Per-vertex shrink factor (0 = none), e.g. for an elastic waistband.

    Returns
    -------
    snapshots : (k, n, 3) float32
    seconds : float
      Wall time of the simulation.
    """
    with tempfile.TemporaryDirectory() as tmp:
        job, out = Path(tmp) / "job.npz", Path(tmp) / "out.npz"
        np.savez(
            job,
            body=np.asarray(bodies, np.float32),
            body_faces=np.asarray(body_faces, np.int32),
            garment=np.asarray(garment, np.float32),
            rest=np.asarray(rest, np.float32),
            faces=np.asarray(faces, np.int32),
            seams=np.asarray(seams, np.int32),
            shrink=np.asarray(shrink, np.float32),
            sew_frames=schedule.sew,
            settle_frames=schedule.settle,
            morph_frames=schedule.morph,
            final_frames=schedule.final,
            **asdict(fabric),
        )
        start = time.perf_counter()
        # One CPU: Blender's threaded cloth solver then sums in a fixed order, so a rebuild
        # reproduces the assets bit for bit.
        pin = ["taskset", "-c", str(min(os.sched_getaffinity(0)))] if shutil.which("taskset") else []
        proc = subprocess.run(
            [*pin, blender_python(), str(SCRIPT), str(job), str(out)],
            capture_output=True,
            text=True,
        )
        seconds = time.perf_counter() - start
        if proc.returncode != 0:
            raise RuntimeError(f"Blender cloth simulation failed ({proc.returncode}):\n{proc.stderr[-4000:]}")
        with np.load(out) as data:
            return data["snapshots"], seconds
