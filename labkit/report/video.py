"""Videos and animations that print: a poster frame plus a filmstrip of evenly spaced frames.

A ``<video>`` (lesson 02's walking humanoid, embedded as a ``data:video/mp4`` source) prints as a
black box with a 0:00 control bar, and an animated GIF prints its first frame only. At export
time we decode the clip (imageio's bundled ffmpeg for video, Pillow for GIF) and write, next to
the player, a print-only block: the poster (the middle frame, large) and a strip of
``STRIP_FRAMES`` evenly spaced frames, each with its time. The report CSS shows the player on
screen and the poster + filmstrip in print (``@media print``); the player also gets the poster
frame, so it never shows as an empty box. A clip that cannot be decoded keeps its player and
prints a visible note instead.
"""

from __future__ import annotations

import base64
import html
import io
import os
import re
import tempfile

import numpy as np

STRIP_FRAMES = 8
JPEG_QUALITY = 88
_VIDEO = re.compile(r"<video\b([^>]*)>(.*?)</video>", re.S | re.I)
_GIF = re.compile(r"<img\b[^>]*?\bsrc=\"data:image/gif;base64,([A-Za-z0-9+/=\s]+)\"[^>]*>", re.I)
_SRC = re.compile(r"\bsrc=\"data:(video/[\w.+-]+);base64,([A-Za-z0-9+/=\s]+)\"", re.I)


def has_animation(text: str) -> bool:
    """True when an HTML output holds a video or an (animated) GIF."""
    return bool(_VIDEO.search(text) or _GIF.search(text))


def _video_frames(data: bytes, mime: str, wanted: int) -> tuple[list[np.ndarray], list[float], float]:
    """Evenly spaced RGB frames of an encoded video with their times, and its duration."""
    import imageio.v2 as imageio  # imageio-ffmpeg's bundled binary decodes mp4/webm/ogg

    suffix = "." + mime.split("/")[1].split(";")[0].replace("quicktime", "mov")
    with tempfile.TemporaryDirectory(prefix="labkit-video-") as tmp:
        path = os.path.join(tmp, "clip" + suffix)
        with open(path, "wb") as f:
            f.write(data)
        reader = imageio.get_reader(path, format="ffmpeg")
        try:
            fps = float(reader.get_meta_data().get("fps") or 25.0)
            frames = [np.asarray(frame) for frame in reader]  # a short clip: decode once, in order
        finally:
            reader.close()
    return *_pick(frames, [i / fps for i in range(len(frames))], wanted), len(frames) / fps


def _gif_frames(data: bytes, wanted: int) -> tuple[list[np.ndarray], list[float], float]:
    from PIL import Image, ImageSequence

    frames, times, t = [], [], 0.0
    with Image.open(io.BytesIO(data)) as img:
        for frame in ImageSequence.Iterator(img):
            frames.append(np.asarray(frame.convert("RGB")))
            times.append(t)
            t += (frame.info.get("duration") or 100) / 1000.0
    return *_pick(frames, times, wanted), t


def _pick(frames: list, times: list[float], wanted: int) -> tuple[list, list[float]]:
    if not frames:
        raise ValueError("no frames decoded")
    idx = sorted(set(np.linspace(0, len(frames) - 1, min(wanted, len(frames))).round().astype(int)))
    return [frames[i] for i in idx], [times[i] for i in idx]


def _jpeg_uri(frame: np.ndarray) -> str:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(frame[..., :3])).save(buf, format="JPEG", quality=JPEG_QUALITY)
    return "data:image/jpeg;base64," + base64.b64encode(buf.getvalue()).decode()


def _print_block(frames: list, times: list[float], duration: float, poster_uri: str, what: str) -> str:
    cells = "".join(
        f'<figure class="labkit-frame"><img class="labkit-video-frame" src="{_jpeg_uri(f)}" '
        f'alt="{what} at {t:.2f} s"><figcaption>t = {t:.2f} s</figcaption></figure>'
        for f, t in zip(frames, times)
    )
    return (
        f'<div class="labkit-video-print" aria-hidden="true">'
        f'<img class="labkit-video-frame labkit-video-poster" src="{poster_uri}" alt="{what}: poster frame">'
        f'<div class="labkit-filmstrip">{cells}</div>'
        f'<div class="labkit-video-note">{what}, {duration:.1f} s: {len(frames)} frames evenly spaced '
        f"(the HTML report plays it)</div></div>"
    )


def _frames_and_poster(decode, *args):
    frames, times, duration = decode(*args, STRIP_FRAMES)
    poster = frames[len(frames) // 2] if len(frames) > 2 else frames[0]
    return frames, times, duration, _jpeg_uri(poster)


def _no_print(what: str, exc: Exception) -> str:
    return (
        f'<div class="labkit-video-print labkit-video-note labkit-missing">{what} could not be '
        f"decoded for print ({html.escape(type(exc).__name__)}): open the HTML report to play it.</div>"
    )


def _video(m: re.Match) -> str:
    attrs, inner = m.group(1), m.group(2)
    src = _SRC.search(attrs) or _SRC.search(inner)
    if src is None:  # a video from a URL: nothing to decode offline, and the CSP blocks it anyway
        return m.group(0)
    try:
        data = base64.b64decode(re.sub(r"\s", "", src.group(2)))
        frames, times, duration, poster = _frames_and_poster(_video_frames, data, src.group(1))
    except Exception as exc:  # a broken clip must not break the report
        return f'<div class="labkit-video">{m.group(0)}{_no_print("The video", exc)}</div>'
    attrs = re.sub(r"\sposter=\"[^\"]*\"", "", attrs)
    player = f'<video{attrs} poster="{poster}">{inner}</video>'
    return (
        f'<div class="labkit-video"><div class="labkit-video-screen">{player}</div>'
        f"{_print_block(frames, times, duration, poster, 'The video')}</div>"
    )


def _gif(m: re.Match) -> str:
    try:
        data = base64.b64decode(re.sub(r"\s", "", m.group(1)))
        frames, times, duration, poster = _frames_and_poster(_gif_frames, data)
    except Exception as exc:  # a broken animation must not break the report
        return f'<div class="labkit-video">{m.group(0)}{_no_print("The animation", exc)}</div>'
    if len(frames) < 2:  # a still GIF prints as it is
        return m.group(0)
    return (
        f'<div class="labkit-video"><div class="labkit-video-screen">{m.group(0)}</div>'
        f"{_print_block(frames, times, duration, poster, 'The animation')}</div>"
    )


def printable(text: str) -> str:
    """An HTML output with every embedded video and animated GIF given its print filmstrip."""
    return _GIF.sub(_gif, _VIDEO.sub(_video, text))
