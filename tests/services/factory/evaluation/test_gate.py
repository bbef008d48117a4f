"""The retraining gate: a candidate worse than the shipped model beyond a tolerance fails."""

import json

from services.factory.evaluation.gate import gate, main, same_photos


def real(
    top_iou=0.72, blouse_ne=0.16, failures=0, dresses_refused=90, blouse_types=0.8, refused=3, blouse_failures=0
) -> dict:
    return {
        "model": {
            "top": {"iou": top_iou},
            "bottom": {"iou": 0.57},
            "all": {"leak": 0.08, "failures": failures, "refused": refused},
        },
        "product": {"garment": {"iou": 0.85}, "all": {"failures": 0}},
        "landmarks": {
            "blouse": {"ne": blouse_ne, "type_accuracy": blouse_types, "failures": blouse_failures},
            "trousers": {"ne": 0.10},
            "dress": {"photos": 200, "refused": dresses_refused},
        },
    }


def synthetic(ne=0.02, version=3, digest=None, auto=0.83) -> dict:
    split = {"generator_version": version, "auto_accuracy": auto} | ({"photos_digest": digest} if digest else {})
    return {"test": {"all": split, "tshirt": {"ne": ne, "pck05": 0.93}}}


def test_real_figures_decide_within_their_tolerances():
    assert gate(real(), real(top_iou=0.715, blouse_ne=0.162), synthetic(), synthetic()) == []
    failed = gate(real(), real(top_iou=0.70, blouse_ne=0.17, failures=5), synthetic(), synthetic())
    assert [f.split(":")[0] for f in failed] == ["model/top/iou", "landmarks/blouse/ne", "model/all/failures"]


def test_fewer_unsupported_garments_refused_is_a_regression():
    assert gate(real(), real(dresses_refused=81), synthetic(), synthetic()) == []
    (failed,) = gate(real(), real(dresses_refused=79), synthetic(), synthetic())
    assert failed.startswith("landmarks/dress/refused: 90.0000 -> 79.0000")


def test_real_tops_refused_or_failed_more_often_is_a_regression():
    assert gate(real(), real(refused=8), synthetic(), synthetic()) == []
    (failed,) = gate(real(), real(refused=28), synthetic(), synthetic())
    assert failed.startswith("model/all/refused: 3.0000 -> 28.0000")
    (failed,) = gate(real(), real(blouse_failures=1), synthetic(), synthetic())
    assert failed.startswith("landmarks/blouse/failures: 0.0000 -> 1.0000")


def test_real_types_told_apart_less_often_is_a_regression():
    assert gate(real(), real(blouse_types=0.785), synthetic(), synthetic()) == []
    (failed,) = gate(real(), real(blouse_types=0.75), synthetic(), synthetic())
    assert failed.startswith("landmarks/blouse/type_accuracy: 0.8000 -> 0.7500")


def test_synthetic_figures_count_only_within_one_generator_version():
    assert gate(None, None, synthetic(0.02), synthetic(0.021)) == []
    assert gate(None, None, synthetic(0.02), synthetic(0.03))[0].startswith("test/tshirt/ne")
    assert gate(real(), real(), synthetic(0.02, 2), synthetic(0.03, 3)) == []  # a new world: real photos decide
    (nothing,) = gate(None, None, synthetic(0.02, 2), synthetic(0.03, 3))
    assert nothing.startswith("no figure")


def test_auto_finding_the_garments_less_often_is_a_regression_on_the_same_photos():
    assert gate(None, None, synthetic(auto=0.83), synthetic(auto=0.822)) == []
    (failed,) = gate(None, None, synthetic(auto=0.83), synthetic(auto=0.81))
    assert failed.startswith("test/all/auto_accuracy: 0.8300 -> 0.8100")
    assert gate(real(), real(), synthetic(auto=0.83, version=2), synthetic(auto=0.5)) == []


def test_a_new_version_that_left_the_test_photos_as_they_were_is_compared_on_them():
    # version 10 changed product shots only: its on-model test split is byte for byte version 9's
    assert gate(real(), real(), synthetic(0.02, 9, "ab12"), synthetic(0.03, 10, "ab12"))[0].startswith("test/tshirt/ne")
    assert gate(real(), real(), synthetic(0.02, 9, "ab12"), synthetic(0.03, 10, "cd34")) == []
    assert gate(real(), real(), synthetic(0.02, 9), synthetic(0.03, 9, "cd34"))[0].startswith("test/tshirt/ne")


def test_the_command_exits_non_zero_on_a_regression(tmp_path, capsys):
    paths = {}
    for name, report in {
        "shipped-real": real(),
        "real": real(top_iou=0.6),
        "shipped-synthetic": synthetic(),
        "synthetic": synthetic(),
    }.items():
        paths[name] = tmp_path / f"{name}.json"
        paths[name].write_text(json.dumps(report))
    argv = [f"--{k}={v}" for k, v in paths.items()]
    assert main(argv) == 1 and "model/top/iou" in capsys.readouterr().err
    paths["real"].write_text(json.dumps(real()))
    assert main(argv) == 0 and "passed" in capsys.readouterr().out


def test_same_photos_needs_every_split_of_the_candidate_on_the_shipped_photos(tmp_path, capsys):
    holdout = {"holdout": synthetic(version=3)["test"]}
    assert same_photos(synthetic() | holdout, synthetic())
    assert not same_photos(synthetic(), synthetic() | holdout)  # no shipped figures of the holdout
    assert not same_photos(synthetic(version=10), synthetic(version=11))
    assert not same_photos(synthetic(), {})
    shipped, candidate = tmp_path / "shipped.json", tmp_path / "candidate.json"
    shipped.write_text(json.dumps(synthetic(version=10)))
    candidate.write_text(json.dumps(synthetic(version=11)))
    argv = ["--same-photos", f"--synthetic={candidate}", f"--shipped-synthetic={shipped}"]
    assert main(argv) == 1 and "not of the candidate" in capsys.readouterr().out
    shipped.write_text(json.dumps(synthetic(version=11)))
    assert main(argv) == 0
