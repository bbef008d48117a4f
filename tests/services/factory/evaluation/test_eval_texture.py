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
