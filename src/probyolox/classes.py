"""Class names, and resolving ``--classes person,car`` to class ids."""

from __future__ import annotations

import difflib
from collections.abc import Sequence

from .errors import ConfigError

__all__ = ["COCO_CLASSES", "resolve_classes"]

#: The 80 COCO detection classes in the contiguous id order of YOLOX (``yolox/data/datasets/
#: coco_classes.py``); person is 0.
COCO_CLASSES: tuple[str, ...] = (
    "person", "bicycle", "car", "motorcycle", "airplane", "bus", "train", "truck", "boat",
    "traffic light", "fire hydrant", "stop sign", "parking meter", "bench", "bird", "cat",
    "dog", "horse", "sheep", "cow", "elephant", "bear", "zebra", "giraffe", "backpack",
    "umbrella", "handbag", "tie", "suitcase", "frisbee", "skis", "snowboard", "sports ball",
    "kite", "baseball bat", "baseball glove", "skateboard", "surfboard", "tennis racket",
    "bottle", "wine glass", "cup", "fork", "knife", "spoon", "bowl", "banana", "apple",
    "sandwich", "orange", "broccoli", "carrot", "hot dog", "pizza", "donut", "cake", "chair",
    "couch", "potted plant", "bed", "dining table", "toilet", "tv", "laptop", "mouse",
    "remote", "keyboard", "cell phone", "microwave", "oven", "toaster", "sink",
    "refrigerator", "book", "clock", "vase", "scissors", "teddy bear", "hair drier",
    "toothbrush",
)  # fmt: skip


def resolve_classes(
    requested: Sequence[str | int], class_names: Sequence[str] | None, num_classes: int
) -> tuple[int, ...]:
    """Map class names or ids to sorted unique class ids.

    Parameters
    ----------
    requested : sequence of str or int
        Names (case-insensitive, ``_`` for spaces allowed) or integer ids (also as digit
        strings).
    class_names : sequence of str or None
        Names in id order, from the checkpoint.
    num_classes : int
        Number of classes of the model.

    Returns
    -------
    tuple of int

    Examples
    --------
    >>> resolve_classes(["person", "2"], COCO_CLASSES, 80)
    (0, 2)
    """
    ids = []
    lookup = {} if class_names is None else {n.lower(): i for i, n in enumerate(class_names)}
    for item in requested:
        if isinstance(item, int) or (isinstance(item, str) and item.strip().isdigit()):
            idx = int(item)
            if not 0 <= idx < num_classes:
                raise ConfigError(f"class id {idx} out of range for a {num_classes}-class model")
            ids.append(idx)
            continue
        name = str(item).strip().lower().replace("_", " ")
        if name in lookup:
            ids.append(lookup[name])
            continue
        if class_names is None:
            raise ConfigError(
                f"class {item!r}: this checkpoint records no class names; give integer ids"
            )
        close = difflib.get_close_matches(name, list(lookup), n=3)
        hint = f"; did you mean {', '.join(map(repr, close))}?" if close else ""
        raise ConfigError(f"unknown class {item!r}{hint} (known: {', '.join(class_names)})")
    if not ids:
        raise ConfigError("no classes given")
    return tuple(sorted(set(ids)))
