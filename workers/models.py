"""The networks of one worker process: loaded once, after the fork (ONNX Runtime sessions
are not fork-safe), and again on the next job if they were missing at start."""

import logging

import cv2

from services.pipeline.digitize import Digitizer
from services.settings import Settings

log = logging.getLogger(__name__)
_digitizer: Digitizer | None = None


def digitizer(settings: Settings) -> Digitizer:
    """This process's ``Digitizer``; raises ``FileNotFoundError`` while the landmark model
    is missing."""
    global _digitizer
    if _digitizer is None:
        # OpenCV's own thread pool would take every core in each worker process: with
        # ``GD_MODEL_THREADS`` for it as for ONNX Runtime, N processes share N cores.
        cv2.setNumThreads(settings.model_threads)
        _digitizer = Digitizer(
            landmark_model=settings.landmark_model,
            inpaint_model=settings.inpaint_model,
            correspondence_model=settings.correspondence_model,
            threads=settings.model_threads,
        )
        log.info(
            "models loaded: landmarks %s, inpainting %s, dense correspondence %s",
            settings.landmark_model,
            "network" if _digitizer.inpainter is not None else "classical (offset)",
            settings.correspondence_model if _digitizer.correspondence is not None else "none",
        )
    return _digitizer


def preload(settings: Settings) -> None:
    """Load the models now if they are there; jobs report the problem otherwise."""
    try:
        digitizer(settings)
    except FileNotFoundError as exc:
        log.warning("models not loaded: %s", exc)
