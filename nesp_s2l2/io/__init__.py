"""File formats: Stokes EXR images read and written by channel name (:mod:`nesp_s2l2.io.exr`)."""

from nesp_s2l2.io.exr import (
    read_exr_channels,
    read_stokes_exr,
    read_stokes_exr_with_channels,
    stokes_channel_names,
    write_exr_channels,
    write_stokes_exr,
)

__all__ = [
    "read_exr_channels",
    "read_stokes_exr",
    "read_stokes_exr_with_channels",
    "stokes_channel_names",
    "write_exr_channels",
    "write_stokes_exr",
]
