"""The artifact store that the settings choose, for the gateway and the workers alike."""

from services.settings import Settings
from services.store.artifacts import ArtifactStore, LocalArtifactStore
from services.store.s3_artifacts import S3ArtifactStore, s3_client


def artifact_store(settings: Settings) -> ArtifactStore:
    """An ``S3ArtifactStore`` on ``GD_S3_BUCKET`` when it is set, else the local folder
    ``GD_STORAGE_DIR``."""
    if settings.s3_bucket:
        return S3ArtifactStore(s3_client(settings), settings.s3_bucket, settings.s3_prefix)
    return LocalArtifactStore(settings.storage_dir)
