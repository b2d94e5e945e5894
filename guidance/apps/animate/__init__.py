"""3-D animation of an approach: ``arpo animate DIR --out FILE``.

- :mod:`~guidance.apps.animate.approach`: :class:`ApproachFrames`, the one time series the
  renderer consumes (chaser pose, target attitude, thrust, ports, cone, keep-out sphere, in
  the target's LVLH frame or its body frame, :class:`DisplayFrame`).
- :mod:`~guidance.apps.animate.loaders`: :func:`load_closed_loop` (a closed-loop run folder),
  :func:`load_solve` (an ``arpo solve`` folder, given the target's attitude),
  :func:`load_approach` (picks the loader), :func:`frames_from_states`,
  :func:`frames_from_reference`.
- :mod:`~guidance.apps.animate.scene`: the geometry (boxes, axes, ports, cone, sphere, arrows).
- :mod:`~guidance.apps.animate.render`: :func:`animate` (GIF with Pillow, MP4 with ffmpeg),
  :func:`render_still` (one frame as PNG), :class:`AnimationOptions`.
"""

from guidance.apps.animate.approach import ApproachFrames, DisplayFrame
from guidance.apps.animate.loaders import (
    frames_from_reference,
    frames_from_states,
    load_approach,
    load_closed_loop,
    load_solve,
)
from guidance.apps.animate.render import (
    AnimationOptions,
    AnimationResult,
    animate,
    camera_path,
    ffmpeg_available,
    frame_indices,
    render_still,
)

__all__ = [
    "AnimationOptions",
    "AnimationResult",
    "ApproachFrames",
    "DisplayFrame",
    "animate",
    "camera_path",
    "ffmpeg_available",
    "frame_indices",
    "frames_from_reference",
    "frames_from_states",
    "load_approach",
    "load_closed_loop",
    "load_solve",
    "render_still",
]
