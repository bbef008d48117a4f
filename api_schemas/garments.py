"""Garment categories and types, their landmark names and the segmentation classes.

A **category** (top, bottom) has one landmark vocabulary and one segmentation class; a
**type** (T-shirt, long sleeve, tank top; trousers, shorts) belongs to one category and has
its own template. A type places its category's landmarks where they fall on it (a long
sleeve's cuffs at the wrist) and marks those it lacks absent (a tank top's cuffs).

Sides are the wearer's (COCO convention): ``left`` is the wearer's left, which appears
on the image's right in a frontal photo. A horizontal flip swaps every left/right pair.
"""

from enum import IntEnum, StrEnum


class Category(StrEnum):
    top = "top"
    bottom = "bottom"


class GarmentType(StrEnum):
    """A digitized garment type: one template each."""

    tshirt = "tshirt"
    long_sleeve = "long_sleeve"
    tank_top = "tank_top"
    trousers = "trousers"
    shorts = "shorts"

    @property
    def category(self) -> Category:
        return CATEGORY_OF[self]


CATEGORY_OF: dict[GarmentType, Category] = {
    GarmentType.tshirt: Category.top,
    GarmentType.long_sleeve: Category.top,
    GarmentType.tank_top: Category.top,
    GarmentType.trousers: Category.bottom,
    GarmentType.shorts: Category.bottom,
}
# A category's types, in the order of the landmark network's type logits.
CATEGORY_TYPES: dict[Category, tuple[GarmentType, ...]] = {
    c: tuple(g for g in GarmentType if CATEGORY_OF[g] is c) for c in Category
}
# The type a category stands for where nothing tells its types apart (a landmark network
# without a type head).
DEFAULT_TYPE: dict[Category, GarmentType] = {Category.top: GarmentType.tshirt, Category.bottom: GarmentType.trousers}

CATEGORY_LANDMARKS: dict[Category, tuple[str, ...]] = {
    Category.top: (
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
    Category.bottom: (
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
# A type's landmarks are its category's, in the same order.
LANDMARK_NAMES: dict[GarmentType, tuple[str, ...]] = {g: CATEGORY_LANDMARKS[c] for g, c in CATEGORY_OF.items()}


class SegmentationClass(IntEnum):
    """The segmentation's classes by id: the network's output channels and the pixel values
    of ``segmentation.png``. A target garment's class is its category's; ``other`` is any other
    clothing or accessory (extend, never renumber)."""

    background = 0
    top = 1
    bottom = 2
    skin = 3
    hair = 4
    other = 5


SEGMENTATION_CLASSES: tuple[str, ...] = tuple(c.name for c in SegmentationClass)
# Names of classes 1 and 2 in datasets written before the categories (same ids).
LEGACY_CLASS_NAMES = {"tshirt": "top", "trousers": "bottom"}
CATEGORY_CLASS: dict[Category, SegmentationClass] = {c: SegmentationClass[c.value] for c in Category}
# The class of each garment type's pixels: its category's.
GARMENT_CLASS: dict[GarmentType, SegmentationClass] = {g: CATEGORY_CLASS[c] for g, c in CATEGORY_OF.items()}


def flip_name(name: str) -> str:
    """Name of the landmark that a horizontal flip maps ``name`` to."""
    if "left" in name:
        return name.replace("left", "right")
    if "right" in name:
        return name.replace("right", "left")
    return name


def flip_permutation(garment: GarmentType | Category) -> list[int]:
    """Index permutation ``p`` with ``flipped[i] = original[p[i]]`` for landmark arrays."""
    names = CATEGORY_LANDMARKS[garment if isinstance(garment, Category) else garment.category]
    return [names.index(flip_name(n)) for n in names]
