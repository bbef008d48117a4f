"""Training one part of the landmark network leaves the rest as it started."""

import pytest
import torch

from services.factory.training.landmark_net import INPUT_HW, TYPES, LandmarkNet
from services.factory.training.train_landmarks import train_only


def test_training_the_type_head_alone_keeps_heatmaps_and_parse():
    torch.manual_seed(0)
    model = LandmarkNet(width=8)
    images = torch.rand(4, 3, *INPUT_HW)
    with torch.no_grad():
        model(images)  # batch norms with statistics of their own
    model.eval()
    with torch.no_grad():
        heat, parse, types, present = model(images)
    opt = torch.optim.SGD(train_only(model, "type"), lr=0.5)
    for _ in range(3):
        _, _, logits, _ = model(images)
        loss = torch.nn.functional.cross_entropy(logits, torch.zeros(4, TYPES).softmax(1))
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert not model.s4.training and model.type_features.training
    model.eval()
    with torch.no_grad():
        heat2, parse2, types2, present2 = model(images)
    assert torch.equal(heat, heat2) and torch.equal(parse, parse2) and torch.equal(present, present2)
    assert (types - types2).abs().max() > 1e-3


def test_the_presence_head_learns_apart_from_the_type_head():
    model = LandmarkNet(width=8)
    learning = {id(p) for p in train_only(model, "presence")}
    assert learning == {id(p) for m in (model.present_features, model.present_logits) for p in m.parameters()}
    assert not model.type_features.training and model.present_features.training


def test_all_of_the_network_learns_without_a_part():
    model = LandmarkNet(width=8)
    assert len(train_only(model, None)) == len(list(model.parameters()))
    assert all(m.training for m in model.modules())


def test_an_unknown_part_is_named():
    with pytest.raises(ValueError, match="'decoder'"):
        train_only(LandmarkNet(width=8), "decoder")
