"""The inpainting card's timing note, from a ``bench.json``."""

import json

from services.factory.evaluation.eval_texture import _timing_note


def test_the_timing_note_names_the_fill_that_ran_and_its_share(tmp_path):
    bench = tmp_path / "bench.json"
    stages = {"inpaint": 50.0, "total": 200.0}
    bench.write_text(
        json.dumps(
            {
                "inpaint": {"hole_fraction": 0.1, "threads": 2, "ring_ms": 40.0},
                "end_to_end": {
                    "photo": "1024x1365",
                    "threads": 2,
                    "auto": {"tshirt": {"total_ms": 210.4, "last_stages_ms": stages, "inpainting": {"tshirt": "ring"}}},
                },
            }
        )
    )
    note = _timing_note(bench)
    assert "tshirt `--inpaint auto` (ring) 210 ms, the inpainting 25% of the last run" in note
    assert "{" not in note


def test_the_filled_atlas_is_scored_over_the_whole_front_against_the_truth(photos):
    import numpy as np

    from api_schemas.garments import GarmentType
    from services.factory.evaluation.eval_texture import seen_texels, transfer_metrics, true_photo_positions
    from services.pipeline.views import canonical_views

    sample = photos[0]
    g, pts = next(iter(sample["landmarks"].items()))
    g = GarmentType(g)
    views = canonical_views(g, 256)
    truth = photos.atlas(0, g, 256)
    seen = seen_texels(photos, sample, g, 256) & views.seen["front"]
    marks = np.column_stack([pts, np.ones(len(pts))])
    positions = true_photo_positions(sample, g, 256)
    m = transfer_metrics(views, sample, marks, truth, seen, positions, outline=True)
    assert 8 < m["filled_psnr"] < 40 and 8 < m["psnr"] < 40
    blank = transfer_metrics(views, sample, marks, np.zeros_like(truth), seen, positions, outline=True)
    assert blank["filled_psnr"] < m["filled_psnr"]  # scored against the truth it is given
