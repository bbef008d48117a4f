"""Garment types, their landmark names and the segmentation classes.

Sides are the wearer's (COCO convention): ``left`` is the wearer's left, which appears
on the image's right in a frontal photo. A horizontal flip swaps every left/right pair.
"""

from enum import IntEnum, StrEnum


class GarmentType(StrEnum):
    tshirt = "tshirt"
    trousers = "trousers"


LANDMARK_NAMES: dict[GarmentType, tuple[str, ...]] = {
    GarmentType.tshirt: (
        "neck_left",
        "neck_front",
        "neck_right",
        "shoulder_left",
        "cuff_left_outer",
        "cuff_left_inner",
        "armpit_left",
        "hem_left",
        "hem_center",
        "hem_right",
        "armpit_right",
        "cuff_right_inner",
        "cuff_right_outer",
        "shoulder_right",
    ),
    GarmentType.trousers: (
        "waist_left",
        "waist_center",
        "waist_right",
        "crotch",
        "hem_left_outer",
        "hem_left_inner",
        "hem_right_inner",
        "hem_right_outer",
    ),
}


class SegmentationClass(IntEnum):
    """The segmentation's classes by id: the network's output channels and the pixel values
    of ``segmentation.png``. A garment's class has the name of its type."""

    background = 0
    tshirt = 1
    trousers = 2
    skin = 3
    hair = 4
    other = 5


SEGMENTATION_CLASSES: tuple[str, ...] = tuple(c.name for c in SegmentationClass)
# The class of each garment type's pixels.
GARMENT_CLASS: dict[GarmentType, SegmentationClass] = {g: SegmentationClass[g.value] for g in GarmentType}


def flip_name(name: str) -> str:
    """Name of the landmark that a horizontal flip maps ``name`` to."""
    if "left" in name:
        return name.replace("left", "right")
    if "right" in name:
        return name.replace("right", "left")
    return name


def flip_permutation(garment: GarmentType) -> list[int]:
    """Index permutation ``p`` with ``flipped[i] = original[p[i]]`` for landmark arrays."""
    names = LANDMARK_NAMES[garment]
    return [names.index(flip_name(n)) for n in names]
