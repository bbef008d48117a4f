"""The job schemas against what the pipeline offers."""


def test_job_options_name_what_the_pipeline_has():
    """The gateway validates options without importing the pipeline: the choices must agree."""
    from typing import get_args

    from api_schemas.jobs import AvatarBody, BackStrategy, InpaintMethod
    from services.pipeline import transfer
    from services.pipeline.avatar import load_avatar
    from services.pipeline.digitize import INPAINT_METHODS

    assert set(get_args(InpaintMethod)) == set(INPAINT_METHODS)
    assert set(get_args(BackStrategy)) == set(get_args(transfer.BackStrategy))
    assert set(get_args(AvatarBody)) == set(load_avatar().bodies)
