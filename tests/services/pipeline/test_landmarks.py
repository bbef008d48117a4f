import numpy as np
import pytest

from api_schemas.garments import Category, SegmentationClass, flip_permutation
from services.pipeline.landmarks import (
    CHANNELS,
    MIN_GARMENT_CONFIDENCE,
    SOFT_ARGMAX_BETA,
    Outputs,
    decode_heatmaps,
    flip_heatmaps,
    framed,
    garment_found,
    in_frame,
    letterbox,
    resized,
)


def gaussian(h: int, w: int, cx: float, cy: float, sigma: float = 1.5) -> np.ndarray:
    """A heatmap whose cell (i, j) has its centre at ((j + 0.5), (i + 0.5)) in cell units."""
    yy, xx = np.mgrid[0:h, 0:w] + 0.5
    return np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * sigma**2))


def soft_peak(h: int, w: int, cx: float, cy: float, sigma: float = 1.0) -> np.ndarray:
    """A heatmap whose soft-argmax weights are a Gaussian of ``sigma`` cells around (cx, cy)."""
    yy, xx = np.mgrid[0:h, 0:w] + 0.5
    return np.maximum(0.0, 1.0 - ((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * SOFT_ARGMAX_BETA * sigma**2))


def test_known_heatmap_decodes_to_its_subpixel_peak():
    peaks = [(10.3, 20.7), (5.5, 5.5), (30.9, 40.1)]
    maps = np.stack([soft_peak(64, 48, x, y) for x, y in peaks])
    xy, value = decode_heatmaps(maps, stride=4)
    assert np.allclose(xy / 4, peaks, atol=0.01)
    assert np.all(value > 0.99)


def test_an_unsure_map_decodes_between_its_candidates():
    """Two equal peaks (a landmark on a plain straight edge): the expectation, not either."""
    maps = (soft_peak(64, 48, 10.0, 30.0) + soft_peak(64, 48, 20.0, 30.0))[None]
    xy, _ = decode_heatmaps(maps, stride=1)
    assert np.allclose(xy, [[15.0, 30.0]], atol=0.01)


def test_a_low_peak_is_not_pulled_to_the_middle_of_the_map():
    """An unsure network's low peak over thousands of cells near zero: the cells under
    PEAK_FLOOR of the peak carry no weight, and a map with nothing positive keeps its peak."""
    low = 0.3 * soft_peak(64, 48, 6.0, 9.0) + 0.01
    xy, value = decode_heatmaps(low[None], stride=1)
    assert np.allclose(xy, [[6.0, 9.0]], atol=0.3)
    assert value[0] == pytest.approx(low.max())
    negative = np.full((1, 64, 48), -0.2)
    negative[0, 40, 30] = -0.1
    xy, _ = decode_heatmaps(negative, stride=1)
    assert np.allclose(xy, [[30.5, 40.5]])


def test_flip_of_heatmaps_maps_to_mirrored_swapped_points():
    rng = np.random.default_rng(0)
    points = rng.uniform([3, 3], [45, 61], size=(22, 2))
    maps = np.stack([gaussian(64, 48, x, y) for x, y in points])
    xy, _ = decode_heatmaps(flip_heatmaps(maps), stride=1)
    expected, _ = decode_heatmaps(maps, stride=1)
    expected[:, 0] = 48 - expected[:, 0]
    for g, sl in CHANNELS.items():
        expected[sl] = expected[sl][flip_permutation(g)]
    assert np.allclose(xy, expected, atol=1e-6)
    assert np.allclose(
        xy,
        np.concatenate([points[sl][flip_permutation(g)] for g, sl in CHANNELS.items()]) * [-1, 1] + [48, 0],
        atol=0.15,
    )
    assert np.allclose(flip_heatmaps(flip_heatmaps(maps)), maps)


def test_a_point_on_the_photo_s_edge_is_out_of_frame():
    xy = np.array([[50.0, 60.0], [1.0, 60.0], [50.0, 118.0], [95.0, 60.0], [-3.0, 60.0], [4.0, 4.0]])
    assert in_frame(xy, (120, 100), 4.0).tolist() == [True, False, False, True, False, True]
    assert in_frame(xy, (120, 100), 0.0).tolist() == [True, True, True, True, False, True]


def test_a_garment_cut_by_the_edge_loses_its_edge_points_one_that_fills_the_frame_keeps_them():
    shorts_cut = np.array([[40.0, 10.0], [60.0, 10.0], [50.0, 40.0], [30.0, 118.5], [70.0, 118.5]])
    sure = np.ones(5, bool)
    assert framed(shorts_cut, (120, 100), 4.0, sure).tolist() == [True, True, True, False, False]
    filling = np.array([[30.0, 1.0], [70.0, 1.0], [50.0, 30.0], [30.0, 118.5], [70.0, 118.5]])
    assert framed(filling, (120, 100), 4.0, sure).tolist() == [True] * 5
    unsure = np.array([True, True, True, True, False])
    assert framed(shorts_cut, (120, 100), 4.0, unsure).tolist() == [True, True, True, False, False]


def test_letterbox_round_trips_points():
    image = np.zeros((1365, 1024, 3), np.uint8)
    boxed, box = letterbox(image, (256, 192))
    assert boxed.shape == (256, 192, 3)
    photo = np.array([[0.0, 0.0], [1024.0, 1365.0], [512.0, 700.0]])
    mapped = photo * box.scale + [box.offset_x, box.offset_y]
    assert np.allclose(box.to_photo(mapped), photo)
    assert mapped[:, 0].max() <= 192 + 1e-6 and mapped[:, 1].max() <= 256 + 1e-6


@pytest.mark.parametrize("side", [1365, 512, 200])
def test_resized_is_an_area_resize_of_the_scale_asked_for(side):
    import cv2

    rng = np.random.default_rng(0)
    photo = cv2.GaussianBlur(rng.integers(0, 256, (side, side, 3), dtype=np.uint8), (0, 0), 4)
    out = resized(photo, 256 / side)
    assert out.shape == (256, 256, 3) and out.dtype == np.uint8
    direct = cv2.resize(photo, (256, 256), interpolation=cv2.INTER_AREA if side > 256 else cv2.INTER_LINEAR)
    assert np.abs(out.astype(int) - direct).mean() < 1.0


def test_flip_test_makes_any_network_mirror_equivariant(tmp_path):
    """With the flip test, a mirrored photo gives exactly the mirrored, left/right-swapped
    heatmaps, whatever the weights (here random ones, only for this property)."""
    import torch

    from services.factory.training.landmark_net import LandmarkNet
    from services.factory.training.train_landmarks import export_onnx
    from services.pipeline.landmarks import LandmarkModel

    torch.manual_seed(0)
    path = tmp_path / "net.onnx"
    export_onnx(LandmarkNet(width=8), path)
    model = LandmarkModel(path, flip_test=True)
    image = np.random.default_rng(0).integers(0, 255, (256, 192, 3), dtype=np.uint8)
    a = model.run(image)[0]
    b = model.run(np.ascontiguousarray(image[:, ::-1]))[0]
    assert np.allclose(flip_heatmaps(b), a, atol=1e-5)


def _random_network(tmp_path, type_head: bool = True):
    """A width-8 network with random weights (for the decoding's properties), with or without
    its type head."""
    import torch

    from services.factory.training.landmark_net import INPUT_HW, LandmarkNet
    from services.factory.training.train_landmarks import export_onnx

    torch.manual_seed(0)
    net = LandmarkNet(width=8)
    path = tmp_path / ("net.onnx" if type_head else "net-no-types.onnx")
    if type_head:
        export_onnx(net, path)
        return path

    class WithoutTypes(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.net = net

        def forward(self, x):
            return self.net(x)[:2]

    torch.onnx.export(
        WithoutTypes().eval(),
        (torch.rand(1, 3, *INPUT_HW),),
        str(path),
        input_names=["image"],
        output_names=["heatmaps", "parse"],
        opset_version=17,
        dynamo=False,
    )
    return path


def _with_type_logits(model, logits):
    """``model`` whose type head answers ``logits (5,)`` (the rest is the network's own)."""
    infer = model._infer

    def fixed(boxed):
        return infer(boxed)._replace(types=np.asarray(logits, np.float32))

    model._infer = fixed
    return model


def test_the_type_head_chooses_the_type_a_forced_type_is_kept_and_questioned(tmp_path):
    from api_schemas.garments import GarmentType
    from services.pipeline.landmarks import LandmarkModel, type_probabilities

    image = np.random.default_rng(1).integers(0, 255, (320, 240, 3), dtype=np.uint8)
    model = LandmarkModel(_random_network(tmp_path), flip_test=False, type_head_categories=frozenset(Category))
    _, _, logits, _ = model.run(image)
    assert logits is not None and logits.shape == (5,)
    probs = type_probabilities(logits, Category.top)
    assert np.isclose(sum(probs.values()), 1.0) and set(probs) == {"tshirt", "long_sleeve", "tank_top"}
    top = model.predict(image, "top")
    (g,) = top.garments
    assert top.type_source == {g: "network"} and top.type_confidence[g] == round(max(probs.values()), 3)

    sure = _with_type_logits(model, [0.0, 9.0, 0.0, 0.0, 9.0])  # a long sleeve and shorts
    found = sure.predict(image, "top")
    assert found.garments == [GarmentType.long_sleeve] and found.warnings == []
    assert sure.predict(image, "bottom").garments == [GarmentType.shorts]
    forced = sure.predict(image, "tshirt")
    assert forced.garments == [GarmentType.tshirt] and forced.type_source == {GarmentType.tshirt: "forced"}
    assert forced.type_confidence[GarmentType.tshirt] < 0.01
    assert forced.warnings == ["tshirt: the photo looks like a long_sleeve (1.00)"]
    unsure = _with_type_logits(model, [0.0, 1.0, 0.0, 0.0, 0.0]).predict(image, "tshirt")
    assert unsure.warnings == []  # only a confident network questions the client


def test_a_network_without_a_type_head_gives_the_category_s_default(tmp_path):
    from api_schemas.garments import GarmentType
    from services.pipeline.landmarks import LandmarkModel

    model = LandmarkModel(_random_network(tmp_path, type_head=False), flip_test=True)
    image = np.random.default_rng(2).integers(0, 255, (256, 192, 3), dtype=np.uint8)
    assert model.run(image)[2] is None
    top = model.predict(image, "top")
    assert top.garments == [GarmentType.tshirt] and top.type_source == {GarmentType.tshirt: "default"}
    assert top.type_confidence == {}


def test_by_default_bottom_types_come_from_the_type_head_and_tops_only_when_it_is_sure(tmp_path):
    """The head's choice among the top types fails on real photos (the module's
    ``TYPE_HEAD_CATEGORIES``): tops keep their default type unless the head is sure of a type
    of ``SURE_TYPES`` (a long sleeve), and a forced top is never questioned."""
    from api_schemas.garments import GarmentType
    from services.pipeline.landmarks import SURE_TYPES, LandmarkModel

    assert SURE_TYPES == {Category.top: {GarmentType.long_sleeve: 0.2, GarmentType.tank_top: 0.95}}
    long_only = {Category.top: {GarmentType.long_sleeve: 0.2}}  # the tank top's skin rule: below
    image = np.random.default_rng(3).integers(0, 255, (256, 192, 3), dtype=np.uint8)
    network = _random_network(tmp_path)
    # top logits (tshirt, long sleeve, tank top): a tank top, then a long sleeve at 0.49, then at 0.16
    for logits, expected, source in (
        ([0.0, 0.0, 9.0, 0.0, 9.0], GarmentType.tshirt, "default"),
        ([0.0, 1.0, 0.6, 0.0, 9.0], GarmentType.long_sleeve, "network"),
        ([1.0, 0.0, 1.0, 0.0, 9.0], GarmentType.tshirt, "default"),
    ):
        model = _with_type_logits(LandmarkModel(network, flip_test=False, sure_types=long_only), logits)
        top = model.predict(image, "top")
        assert top.garments == [expected] and top.type_source == {expected: source}
        assert model.predict(image, "tshirt").warnings == []
        bottom = model.predict(image, "bottom")
        assert bottom.garments == [GarmentType.shorts] and bottom.type_source == {GarmentType.shorts: "network"}
    assert top.type_confidence == {}
    unsure = _with_type_logits(LandmarkModel(network, flip_test=False, sure_types={}), [0.0, 9.0, 0.0, 0.0, 9.0])
    assert unsure.predict(image, "top").garments == [GarmentType.tshirt]


def _parse_and_peaks(top_share: float, person_share: float, peak: float) -> tuple[np.ndarray, np.ndarray]:
    """A 64x48 parse with ``top_share`` of its cells top and ``person_share`` skin, and heatmaps
    whose every channel peaks at ``peak``."""
    labels = np.zeros(64 * 48, np.uint8)
    n_top, n_skin = int(top_share * labels.size), int(person_share * labels.size)
    labels[:n_top] = SegmentationClass.top
    labels[n_top : n_top + n_skin] = SegmentationClass.skin
    heatmaps = np.zeros((22, 64, 48), np.float32)
    heatmaps[:, 10, 10] = peak
    return labels.reshape(64, 48), heatmaps


@pytest.mark.parametrize(
    ("top", "person", "peak", "found"),
    [
        (0.3, 0.1, 0.45, True),  # worn, sure enough
        (0.3, 0.1, 0.35, False),  # worn, unsure: a dress's bodice, say
        (0.3, 0.0, 0.35, True),  # a product shot: no one in it
        (0.1, 0.0, 0.35, False),  # too little of the photo for an unsure top
        (0.3, 0.0, 0.28, False),  # as unsure as a plain backdrop
    ],
)
def test_a_top_alone_in_a_product_shot_is_found_from_a_lower_peak(top, person, peak, found):
    labels, heatmaps = _parse_and_peaks(top, person, peak)
    assert garment_found(Category.top, labels, heatmaps, 0.02, MIN_GARMENT_CONFIDENCE) is found


def test_a_bottom_needs_the_full_peak_in_a_product_shot_too():
    labels, heatmaps = _parse_and_peaks(0.0, 0.0, 0.35)
    labels[labels == SegmentationClass.background] = SegmentationClass.bottom
    assert not garment_found(Category.bottom, labels, heatmaps, 0.02, MIN_GARMENT_CONFIDENCE)


def test_a_sure_tank_top_needs_bare_arms_beside_it(tmp_path):
    """The head gives flat sleeved sweaters a tank top's probability: a tank top is chosen only
    where the parse shows skin over ``BARE_ARMS`` of the top's area."""
    from api_schemas.garments import GarmentType, SegmentationClass
    from services.pipeline.landmarks import BARE_ARMS, LandmarkModel

    model = LandmarkModel(_random_network(tmp_path), flip_test=False)
    logits = np.array([0.0, 0.0, 9.0, 0.0, 9.0], np.float32)  # a tank top at 0.9998
    segmentation = np.full((40, 30), SegmentationClass.top, np.uint8)
    assert model._sure_type(Category.top, logits, segmentation) is None  # laid flat: no skin
    segmentation[:, :10] = SegmentationClass.skin  # skin over half the top's area
    assert BARE_ARMS[GarmentType.tank_top] < 0.5
    sure = model._sure_type(Category.top, logits, segmentation)
    assert sure is not None and sure[0] is GarmentType.tank_top and sure[1] > 0.99
    less_sure = np.array([0.0, 0.0, 2.5, 0.0, 9.0], np.float32)  # 0.86: under 0.95
    assert model._sure_type(Category.top, less_sure, segmentation) is None


def test_the_other_bias_moves_pixels_out_of_other_and_nowhere_else(tmp_path):
    """``other_bias`` lowers the ``other`` logit alone: a parse that calls every pixel ``other``
    by less than the bias calls them the runner-up, the other classes keep their pixels."""
    from services.pipeline.landmarks import LandmarkModel

    def parse_of(heatmaps):
        logits = np.zeros((6, *heatmaps.shape[1:]), np.float32)
        logits[SegmentationClass.top, :, : logits.shape[2] // 2] = 2.0  # left: top, sure
        logits[SegmentationClass.other, :, logits.shape[2] // 2 :] = 0.5  # right: other over background, unsure
        logits[SegmentationClass.bottom, :, logits.shape[2] // 2 :] = 0.2
        return logits

    image = np.full((256, 192, 3), 128, np.uint8)
    labels = {}
    for bias in (0.0, 1.0):
        model = LandmarkModel(_random_network(tmp_path), flip_test=False, other_bias=bias, relabel=False)
        infer = model._infer
        model._infer = lambda boxed, infer=infer: Outputs(heat := infer(boxed)[0], parse_of(heat), None, None)
        labels[bias] = model.predict(image, "top").segmentation
    right = slice(120, None)
    assert (labels[0.0][:, right] == SegmentationClass.other).mean() > 0.99
    assert (labels[1.0][:, right] == SegmentationClass.bottom).mean() > 0.99
    assert (labels[0.0][:, :60] == labels[1.0][:, :60]).all()


def test_a_photo_of_other_clothing_alone_counts_it_before_the_bias(tmp_path):
    """Where no garment is found the share of other clothing is the unbiased parse's: a dress
    is refused as unsupported, not as empty."""
    from services.pipeline.landmarks import LandmarkModel

    model = LandmarkModel(_random_network(tmp_path), flip_test=False, other_bias=1.0)
    infer = model._infer

    def unsure_other(boxed):
        heat = np.zeros_like(infer(boxed)[0])  # no landmark: nothing found
        logits = np.zeros((6, *heat.shape[1:]), np.float32)
        logits[SegmentationClass.other] = 0.5
        return Outputs(heat, logits, None, None)

    model._infer = unsure_other
    prediction = model.predict(np.full((256, 192, 3), 128, np.uint8), "auto")
    assert prediction.garments == [] and prediction.other_share > 0.99
    assert not (prediction.segmentation == SegmentationClass.other).any()


def _peaks_sure_where(model, surer_without_bars: bool):
    """``model`` whose heatmaps peak at 0.9 on an input without letterbox bars (white rows) and
    0.5 with them, or the other way round; its parse calls every cell a top."""
    infer = model._infer
    calls = []

    def patched(boxed):
        heat, parse, types, _ = infer(boxed)  # no presence head: the heatmaps decide
        barred = bool((boxed[0] == 255).all())
        peak = 0.9 if barred != surer_without_bars else 0.5
        heat = np.zeros_like(heat)
        heat[:, 30, 20] = peak
        parse = np.zeros_like(parse)
        parse[SegmentationClass.top] = 5.0
        calls.append(boxed.shape)
        return Outputs(heat, parse, types, None)

    model._infer = patched
    return calls


@pytest.mark.parametrize("surer_in_the_centre", [True, False])
def test_a_wide_photo_keeps_the_view_the_network_is_surer_of(tmp_path, surer_in_the_centre):
    """A square photo also runs as its centre 3:4 window (no letterbox bars); the surer view is
    kept, and a centre view comes back in the photo's coordinates with its window."""
    from services.pipeline.landmarks import LandmarkModel

    model = LandmarkModel(_random_network(tmp_path), flip_test=False, relabel=False, merge_pieces=False, hem=False)
    _peaks_sure_where(model, surer_in_the_centre)
    photo = np.full((256, 256, 3), 128, np.uint8)
    prediction = model.predict(photo, "top")
    (points,) = prediction.landmarks.values()
    if surer_in_the_centre:
        assert prediction.window == (32, 0, 224, 256)
        alone = model.predict(np.ascontiguousarray(photo[:, 32:224]), "top")
        (expected,) = alone.landmarks.values()
        assert np.allclose(points[:, :2], expected[:, :2] + [32, 0]) and np.allclose(points[:, 3], 0.9)
        assert (prediction.segmentation[:, :32] == 0).all() and (prediction.segmentation[:, 224:] == 0).all()
        assert (prediction.segmentation[:, 32:224] == SegmentationClass.top).all()
    else:
        assert prediction.window is None and np.allclose(points[:, 3], 0.9)
        assert (prediction.segmentation[32:224] == SegmentationClass.top).all()


def test_a_large_wide_photo_s_centre_view_maps_back_as_its_window_alone_does(tmp_path):
    """A square photo larger than the input is resized once for both views; the centre view's
    landmarks land where the centre window's own prediction puts them."""
    from services.pipeline.landmarks import LandmarkModel

    model = LandmarkModel(_random_network(tmp_path), flip_test=False, relabel=False, merge_pieces=False, hem=False)
    _peaks_sure_where(model, True)
    photo = np.full((1365, 1365, 3), 128, np.uint8)
    prediction = model.predict(photo, "top")
    x0, width = (1365 - 1024) // 2, 1024
    assert prediction.window == (x0, 0, x0 + width, 1365)
    (points,) = prediction.landmarks.values()
    (alone,) = model.predict(np.ascontiguousarray(photo[:, x0 : x0 + width]), "top").landmarks.values()
    # the one resize moves the window's edge by under a photo pixel
    assert np.abs(points[:, :2] - alone[:, :2] - [x0, 0]).max() < 1.0


def test_a_photo_of_the_network_s_aspect_runs_once(tmp_path):
    from services.pipeline.landmarks import LandmarkModel

    model = LandmarkModel(_random_network(tmp_path), flip_test=False)
    calls = _peaks_sure_where(model, True)
    assert model.predict(np.full((400, 300, 3), 128, np.uint8), "auto").window is None
    assert len(calls) == 1
    model.wide_view = False
    assert model.predict(np.full((300, 300, 3), 128, np.uint8), "auto").window is None
    assert len(calls) == 2


def test_auto_finds_what_the_whole_photo_shows_even_where_the_centre_view_is_surer(tmp_path):
    """The centre view finds more of everything (a skirt's wearer's top, but also a dress called a
    top): ``auto``'s garments are the whole photo's, their landmarks the surer view's."""
    from services.pipeline.landmarks import LandmarkModel

    model = LandmarkModel(_random_network(tmp_path), flip_test=False, relabel=False, merge_pieces=False, hem=False)
    infer = model._infer

    def patched(boxed):
        heat, parse, types, _ = infer(boxed)  # no presence head: the heatmaps decide
        centre = not bool((boxed[0] == 255).all())
        heat = np.zeros_like(heat)
        heat[CHANNELS[Category.top], 20, 20] = 0.9 if centre else 0.5
        heat[CHANNELS[Category.bottom], 50, 20] = 0.9 if centre else 0.3  # under MIN_GARMENT_CONFIDENCE
        parse = np.zeros_like(parse)
        parse[SegmentationClass.top, :32] = 5.0
        parse[SegmentationClass.bottom, 32:] = 5.0
        return Outputs(heat, parse, types, None)

    model._infer = patched
    prediction = model.predict(np.full((256, 256, 3), 128, np.uint8), "auto")
    assert [g.category for g in prediction.garments] == [Category.top]
    assert prediction.window == (32, 0, 224, 256)


def test_auto_finds_only_the_categories_the_presence_head_sees(tmp_path):
    from services.pipeline.landmarks import LandmarkModel, presence

    assert presence(np.array([0.0, 2.0]), Category.top) == 0.5
    image = np.random.default_rng(4).integers(0, 255, (256, 192, 3), dtype=np.uint8)
    model = LandmarkModel(_random_network(tmp_path), flip_test=False, relabel=False, min_garment_confidence=0.0)
    infer = model._infer
    assert infer(letterbox(image, model.input_hw)[0]).present.shape == (2,)

    def parsed(boxed, present):  # a top above a bottom, whatever the presence head says
        out = infer(boxed)
        parse = np.zeros_like(out.parse)
        parse[SegmentationClass.top, :32] = 5.0
        parse[SegmentationClass.bottom, 32:] = 5.0
        return out._replace(parse=parse, present=np.asarray(present, np.float32))

    for logits, found, other in (([9, 9], {"top", "bottom"}, 0.0), ([9, -9], {"top"}, 0.5), ([-9, -9], set(), 1.0)):
        model._infer = lambda boxed, z=logits: parsed(boxed, z)
        prediction = model.predict(image, "auto")
        assert {g.category.value for g in prediction.garments} == found
        # What the presence head turned down counts as other clothing (a dress: unsupported).
        assert prediction.other_share == pytest.approx(other, abs=0.02)
    # A category asked for is digitized whatever the presence head says.
    assert model.predict(image, "top").garments
