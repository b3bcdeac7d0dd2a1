"""The dataset a model is fitted to and scored on (:func:`as_training_set`): a dataset read by
:func:`nesp_s2l2.data.load_dataset`, put in the training channels, with the Stokes components no
training view observes masked out of every split, masks that are the same at every pixel
stored once (:func:`compact_mask`) and the training views' images in one tensor
(:func:`stack_images`); and the channel conversions the readers share."""

from __future__ import annotations

import dataclasses

import torch

from nesp_s2l2.data.dofp import mono_stokes
from nesp_s2l2.data.spectral import channel_wavelengths
from nesp_s2l2.data.types import MONO, PolarDataset, View

__all__ = [
    "in_channels",
    "view_in_channels",
    "mask_components",
    "compact_mask",
    "stack_images",
    "observed_components",
    "as_training_set",
]


def in_channels(
    stokes: torch.Tensor, names: list[str], wanted: list[str], source: str
) -> torch.Tensor:
    """A Stokes image ``(H, W, C, 4)`` with colour channels ``names`` in the channels
    ``wanted``: the same, a subset (picked), or ``["mono"]`` from R, G, B (what the mono
    sensor sees, :func:`nesp_s2l2.data.dofp.mono_stokes`). ValueError naming ``source``
    otherwise."""
    if names == wanted:
        return stokes
    if wanted == [MONO] and sorted(names) == ["B", "G", "R"]:
        return mono_stokes(stokes[:, :, [names.index(c) for c in ("R", "G", "B")]])
    missing = [c for c in wanted if c not in names]
    if missing:
        raise ValueError(
            f"{source}: has colour channels {names}, cannot give the training channels {wanted}"
        )
    return stokes[:, :, [names.index(c) for c in wanted]]


def observed_components(views: list[View]) -> torch.Tensor:
    """``(4,)`` bool: which Stokes components some view observes somewhere (a view without
    a mask observes everything; a DoFP capture never observes s3)."""
    seen = torch.zeros(4, dtype=torch.bool)
    for view in views:
        if view.mask is None:
            return torch.ones(4, dtype=torch.bool)
        seen |= view.mask.reshape(-1, 4).any(0)
    return seen


def as_training_set(
    dataset: PolarDataset, train_split: str = "train", channels: list[str] | None = None
) -> PolarDataset:
    """``dataset`` as a model is fitted to and scored on it: with ``channels`` every split is
    converted to those channels (:func:`view_in_channels`, e.g. ``["mono"]``: clean R, G, B
    Stokes as a mono sensor would see them); Stokes components that no view of ``train_split``
    observes (s3 of a DoFP camera) are masked out of every other split too: a model is not
    scored on what it never saw (the metrics report them as not observed). Last, every mask
    that is the same at every pixel (a DoFP capture without a saturated pixel: all but s3)
    is stored once per (channel, component) (:func:`compact_mask`), and the images of
    ``train_split`` are moved into one tensor (:func:`stack_images`: a training batch then
    reads its targets in one gather). Values are unchanged throughout."""
    if channels is not None and list(channels) != dataset.channels:
        for split, views in dataset.splits.items():
            dataset.splits[split] = [
                view_in_channels(v, dataset.channels, list(channels), f"{dataset.root}: {v.name}")
                for v in views
            ]
        dataset = dataclasses.replace(
            dataset,
            channels=list(channels),
            wavelengths_nm=channel_wavelengths(list(channels), f"{dataset.root}: channels"),
        )
    has_train = bool(dataset.splits.get(train_split))
    seen = observed_components(dataset.splits.get(train_split) or [])
    if has_train and not bool(seen.all()):
        for split, views in dataset.splits.items():
            if split != train_split:
                dataset.splits[split] = [mask_components(v, seen) for v in views]
    for views in dataset.splits.values():
        _compact_masks(views)
    if has_train:
        stack_images(dataset.splits[train_split])
    return dataset


def _compact_masks(views: list[View]) -> None:
    """:func:`compact_mask` of every view's mask, the list changed in place (no old view
    outlives its update)."""
    for i, v in enumerate(views):
        if v.mask is not None:
            views[i] = dataclasses.replace(v, mask=compact_mask(v.mask))


def stack_images(views: list[View]) -> None:
    """Move the Stokes images of ``views`` (the list is changed in place) into one
    ``(V, H, W, C, 4)`` tensor, each view's ``stokes`` becoming its slice (same values).
    One view at a time, so that each old image can be freed as soon as it is copied: the
    peak is the stacked images plus one view's, where nothing else holds the old views.
    Nothing is done for fewer than two views, views without images or with images of
    different shapes, dtypes or devices, or images stacked already."""
    images = [v.stokes for v in views]
    if len(views) < 2 or any(im is None for im in images):
        return
    first = torch.as_tensor(images[0])
    if any(
        tuple(im.shape) != tuple(first.shape)
        or im.dtype != first.dtype
        or im.device != first.device
        for im in images
    ):
        return
    if all(im.untyped_storage().data_ptr() == first.untyped_storage().data_ptr() for im in images):
        return  # one storage already (e.g. stacked before)
    stack = torch.empty((len(views), *first.shape), dtype=first.dtype, device=first.device)
    del images, first
    for i in range(len(views)):
        stack[i].copy_(views[i].stokes)
        views[i] = dataclasses.replace(views[i], stokes=stack[i])


def view_in_channels(view: View, names: list[str], wanted: list[str] | None, source: str) -> View:
    """``view`` (colour channels ``names``) with its Stokes image and mask in the channels
    ``wanted``: a subset of ``names`` in any order, or ``["mono"]`` (:func:`in_channels`; a
    component of the mono mix is observed where every colour's is). ``view`` itself when
    ``wanted`` is None or ``names``, or when it has no image; a one-line ValueError naming
    ``source`` for a channel ``names`` lacks."""
    if wanted is None or list(wanted) == list(names) or view.stokes is None:
        return view
    names, wanted = list(names), list(wanted)
    stokes = in_channels(view.stokes, names, wanted, source)
    mask = None
    if view.mask is not None:  # a component is observed in a mono mix when all colours are
        if wanted == [MONO] and names != wanted:
            mask = view.mask.all(dim=2, keepdim=True)
        else:
            mask = view.mask[:, :, [names.index(c) for c in wanted]]
    return dataclasses.replace(view, stokes=stokes, mask=mask)


def mask_components(view: View, observed: torch.Tensor) -> View:
    """``view`` with the components ``observed`` ``(4,)`` lacks marked unobserved (a view
    without a mask gets ``observed`` at every pixel, stored once: :func:`compact_mask`)."""
    if view.stokes is None:
        return view
    if view.mask is None:
        shape = tuple(view.stokes.shape)
        return dataclasses.replace(view, mask=observed.to(torch.bool).clone().expand(shape))
    return dataclasses.replace(view, mask=view.mask & observed)


def compact_mask(mask: torch.Tensor) -> torch.Tensor:
    """``mask`` ``(H, W, C, 4)`` bool with the same values, stored once per (channel,
    component) when every pixel has the same ``(C, 4)`` (a stride-0 expansion of it: C·4
    bytes instead of H·W·C·4); ``mask`` itself when pixels differ."""
    if mask.dim() != 4 or mask.shape[0] * mask.shape[1] == 0:
        return mask
    if mask.stride(0) == 0 and mask.stride(1) == 0:
        return mask  # compact already
    flat = mask.reshape(-1, *mask.shape[2:])
    first = flat[0]
    if not bool((flat == first).all()):
        return mask
    return first.clone().expand(mask.shape)
