"""Images for ``render`` (``docs/env-protocol.md`` §3.4), in pure Python.

- PNG writers: :func:`png_rgb`, :func:`png_rgba`, :func:`png_gray8`, :func:`png_gray16`
  (``zlib`` + ``struct`` + CRC-32, non-interlaced).
- A minimal PNG reader, :func:`read_png`: 8-bit gray, gray+alpha, RGB and RGBA and 16-bit
  gray, non-interlaced, all five filter types; what the checker needs to verify a render.
- :func:`b64` / :func:`unb64` for the base64 text the protocol carries.
- :class:`Canvas`: an RGB raster with an object mask painted alongside (mask value
  ``1 + object index``, 0 where no object is seen; later paint covers earlier paint), and
  :func:`render_result`, which turns a canvas into the ``render`` result.

The canvas's pixel origin is the **top-left** corner, ``x`` to the right and ``y`` down, as
in the PNG. (The protocol's ``boxes`` use a bottom-left origin; :meth:`Canvas.boxes`
converts.)
"""

import base64
import binascii
import math
import struct
import sys
import zlib
from array import array
from typing import Dict, List, Mapping, Optional, Sequence, Tuple, Union

__all__ = [
    "PngError",
    "Png",
    "encode_png",
    "png_rgb",
    "png_rgba",
    "png_gray8",
    "png_gray16",
    "read_png",
    "b64",
    "unb64",
    "Canvas",
    "render_result",
]

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

# colour type -> samples per pixel
_CHANNELS = {0: 1, 2: 3, 4: 2, 6: 4}

RGB = Tuple[int, int, int]
BytesLike = Union[bytes, bytearray, memoryview]


class PngError(ValueError):
    """The data is not a PNG this module reads."""


def _chunk(tag: bytes, data: bytes) -> bytes:
    crc = zlib.crc32(tag + data) & 0xFFFFFFFF
    return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", crc)


def encode_png(
    width: int,
    height: int,
    color_type: int,
    bit_depth: int,
    samples: BytesLike,
    level: int = 6,
) -> bytes:
    """A PNG of raw samples (rows top to bottom, 16-bit samples big-endian), filter type 0
    (None) on every row."""
    if width <= 0 or height <= 0:
        raise ValueError("a PNG is at least 1x1 pixels")
    if color_type not in _CHANNELS or bit_depth not in (8, 16):
        raise ValueError("unsupported colour type %d / bit depth %d" % (color_type, bit_depth))
    stride = width * _CHANNELS[color_type] * (bit_depth // 8)
    data = bytes(samples)
    if len(data) != stride * height:
        raise ValueError("expected %d bytes of samples, got %d" % (stride * height, len(data)))
    raw = bytearray()
    for y in range(height):
        raw.append(0)
        raw += data[y * stride : (y + 1) * stride]
    ihdr = struct.pack(">IIBBBBB", width, height, bit_depth, color_type, 0, 0, 0)
    return (
        PNG_SIGNATURE
        + _chunk(b"IHDR", ihdr)
        + _chunk(b"IDAT", zlib.compress(bytes(raw), level))
        + _chunk(b"IEND", b"")
    )


def png_rgb(width: int, height: int, pixels: BytesLike) -> bytes:
    """An 8-bit RGB PNG; ``pixels`` holds ``width * height * 3`` bytes, row by row."""
    return encode_png(width, height, 2, 8, pixels)


def png_rgba(width: int, height: int, pixels: BytesLike) -> bytes:
    """An 8-bit RGBA PNG; ``pixels`` holds ``width * height * 4`` bytes, row by row."""
    return encode_png(width, height, 6, 8, pixels)


def png_gray8(width: int, height: int, pixels: Union[BytesLike, Sequence[int]]) -> bytes:
    """An 8-bit grayscale PNG; ``pixels`` holds ``width * height`` values 0-255."""
    return encode_png(width, height, 0, 8, bytes(pixels))


def png_gray16(width: int, height: int, values: Sequence[int]) -> bytes:
    """A 16-bit grayscale PNG; ``values`` holds ``width * height`` values 0-65535."""
    a = array("H", values)
    if sys.byteorder == "little":
        a.byteswap()
    return encode_png(width, height, 0, 16, a.tobytes())


class Png:
    """A decoded PNG: size, format and the unfiltered samples (16-bit ones big-endian)."""

    def __init__(self, width: int, height: int, color_type: int, bit_depth: int, samples: bytes) -> None:
        self.width = width
        self.height = height
        self.color_type = color_type
        self.bit_depth = bit_depth
        self.samples = samples

    @property
    def channels(self) -> int:
        return _CHANNELS[self.color_type]

    @property
    def is_gray(self) -> bool:
        return self.color_type == 0

    def values(self) -> List[int]:
        """Every sample as an integer (row by row, channel by channel)."""
        if self.bit_depth == 8:
            return list(self.samples)
        a = array("H")
        a.frombytes(self.samples)
        if sys.byteorder == "little":
            a.byteswap()
        return a.tolist()

    def rgb(self) -> bytes:
        """The pixels as 8-bit RGB (alpha dropped, gray replicated)."""
        if self.bit_depth != 8:
            raise PngError("rgb() needs 8-bit samples")
        s = self.samples
        if self.color_type == 2:
            return bytes(s)
        out = bytearray(self.width * self.height * 3)
        if self.color_type == 6:
            out[0::3] = s[0::4]
            out[1::3] = s[1::4]
            out[2::3] = s[2::4]
        elif self.color_type == 0:
            out[0::3] = s
            out[1::3] = s
            out[2::3] = s
        else:  # gray + alpha
            g = s[0::2]
            out[0::3] = g
            out[1::3] = g
            out[2::3] = g
        return bytes(out)


def _unfilter(raw: bytes, width: int, height: int, bpp: int, stride: int) -> bytes:
    out = bytearray(stride * height)
    prev = bytearray(stride)
    pos = 0
    for y in range(height):
        if pos >= len(raw):
            raise PngError("image data ends early (row %d)" % y)
        f = raw[pos]
        line = raw[pos + 1 : pos + 1 + stride]
        pos += 1 + stride
        if len(line) != stride:
            raise PngError("image data ends early (row %d)" % y)
        if f == 0:
            cur = bytearray(line)
        elif f == 1:  # Sub
            cur = bytearray(line)
            for i in range(bpp, stride):
                cur[i] = (cur[i] + cur[i - bpp]) & 0xFF
        elif f == 2:  # Up
            cur = bytearray((a + b) & 0xFF for a, b in zip(line, prev))
        elif f == 3:  # Average
            cur = bytearray(line)
            for i in range(stride):
                left = cur[i - bpp] if i >= bpp else 0
                cur[i] = (cur[i] + ((left + prev[i]) >> 1)) & 0xFF
        elif f == 4:  # Paeth
            cur = bytearray(line)
            for i in range(stride):
                if i >= bpp:
                    a = cur[i - bpp]
                    c = prev[i - bpp]
                else:
                    a = c = 0
                b = prev[i]
                p = a + b - c
                pa = abs(p - a)
                pb = abs(p - b)
                pc = abs(p - c)
                if pa <= pb and pa <= pc:
                    pr = a
                elif pb <= pc:
                    pr = b
                else:
                    pr = c
                cur[i] = (cur[i] + pr) & 0xFF
        else:
            raise PngError("unknown filter type %d in row %d" % (f, y))
        out[y * stride : (y + 1) * stride] = cur
        prev = cur
    if pos != len(raw):
        raise PngError("%d bytes of image data after the last row" % (len(raw) - pos))
    return bytes(out)


def read_png(data: BytesLike) -> Png:
    """Decode a non-interlaced PNG of 8-bit gray, gray+alpha, RGB or RGBA, or 16-bit gray.
    Raises :class:`PngError` for anything else or for damaged data (CRCs are checked)."""
    data = bytes(data)
    if not data.startswith(PNG_SIGNATURE):
        raise PngError("not a PNG (bad signature)")
    pos = len(PNG_SIGNATURE)
    header: Optional[Tuple[int, int, int, int]] = None
    idat = bytearray()
    ended = False
    first = True
    while pos < len(data):
        if pos + 8 > len(data):
            raise PngError("truncated chunk header")
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        tag = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        crc_bytes = data[pos + 8 + length : pos + 12 + length]
        if len(body) != length or len(crc_bytes) != 4:
            raise PngError("truncated %r chunk" % tag)
        if struct.unpack(">I", crc_bytes)[0] != zlib.crc32(tag + body) & 0xFFFFFFFF:
            raise PngError("bad CRC in %r chunk" % tag)
        pos += 12 + length
        if first:
            if tag != b"IHDR":
                raise PngError("the first chunk is not IHDR")
            first = False
        if tag == b"IHDR":
            if length != 13:
                raise PngError("bad IHDR length")
            w, h, depth, ctype, comp, filt, interlace = struct.unpack(">IIBBBBB", body)
            if w == 0 or h == 0:
                raise PngError("zero width or height")
            if comp != 0 or filt != 0:
                raise PngError("unknown compression or filter method")
            if interlace != 0:
                raise PngError("interlaced PNGs are not supported")
            if ctype not in _CHANNELS:
                raise PngError("colour type %d is not supported (palette?)" % ctype)
            if depth not in (8, 16) or (depth == 16 and ctype != 0):
                raise PngError("bit depth %d with colour type %d is not supported" % (depth, ctype))
            header = (w, h, depth, ctype)
        elif tag == b"IDAT":
            idat += body
        elif tag == b"IEND":
            ended = True
            break
        elif tag == b"PLTE":
            pass  # allowed (a suggested palette) for truecolour images
        elif tag[:1].isupper():
            raise PngError("unknown critical chunk %r" % tag)
    if header is None:
        raise PngError("no IHDR chunk")
    if not ended:
        raise PngError("no IEND chunk")
    w, h, depth, ctype = header
    try:
        raw = zlib.decompress(bytes(idat))
    except zlib.error as e:
        raise PngError("image data does not decompress: %s" % e) from None
    bpp = _CHANNELS[ctype] * depth // 8
    stride = w * bpp
    return Png(w, h, ctype, depth, _unfilter(raw, w, h, bpp, stride))


def b64(data: BytesLike) -> str:
    """Standard base64 text of ``data`` (what ``image`` and ``mask`` carry)."""
    return base64.b64encode(bytes(data)).decode("ascii")


def unb64(text: str) -> bytes:
    """Decode standard base64 strictly; raises ``ValueError`` on bad input."""
    try:
        return base64.b64decode(text.encode("ascii"), validate=True)
    except (binascii.Error, UnicodeEncodeError) as e:
        raise ValueError("not base64: %s" % e) from None


def _px(v: float) -> int:
    return int(math.floor(v + 0.5))


class Canvas:
    """An RGB image with an object mask: paint rectangles and circles in drawing order (later
    covers earlier). Painting with ``object_index=i`` marks the pixels as object ``i`` of the
    task's ``objects`` list (mask value ``i + 1``); painting with ``object_index=None`` (a
    table, a wall) shows no object there (mask 0). Origin top-left, ``x`` right, ``y`` down;
    coordinates may be floats and are rounded to pixel edges."""

    def __init__(self, width: int, height: int, background: Sequence[int] = (255, 255, 255)) -> None:
        if width <= 0 or height <= 0:
            raise ValueError("a canvas is at least 1x1 pixels")
        self.width = int(width)
        self.height = int(height)
        self.rgb = bytearray(bytes(_rgb(background)) * (self.width * self.height))
        self.mask = array("H", [0]) * (self.width * self.height)
        self._painted: Dict[int, bytearray] = {}

    def _paint_span(self, y: int, x0: int, x1: int, rgb: RGB, value: int, painted: Optional[bytearray]) -> None:
        n = x1 - x0
        if n <= 0:
            return
        start = y * self.width + x0
        self.rgb[start * 3 : (start + n) * 3] = bytes(rgb) * n
        self.mask[start : start + n] = array("H", [value]) * n
        if painted is not None:
            painted[start : start + n] = b"\x01" * n

    def _target(self, object_index: Optional[int]) -> Tuple[int, Optional[bytearray]]:
        if object_index is None:
            return 0, None
        if not 0 <= object_index < 65535:
            raise ValueError("object index %r out of range" % object_index)
        painted = self._painted.get(object_index)
        if painted is None:
            painted = self._painted[object_index] = bytearray(self.width * self.height)
        return object_index + 1, painted

    def fill_rect(
        self,
        x0: float,
        y0: float,
        x1: float,
        y1: float,
        rgb: Sequence[int],
        object_index: Optional[int] = None,
    ) -> None:
        """Paint the pixels of ``[x0, x1) x [y0, y1)`` (clipped to the canvas)."""
        colour = _rgb(rgb)
        value, painted = self._target(object_index)
        ax0, ax1 = max(0, _px(min(x0, x1))), min(self.width, _px(max(x0, x1)))
        ay0, ay1 = max(0, _px(min(y0, y1))), min(self.height, _px(max(y0, y1)))
        for y in range(ay0, ay1):
            self._paint_span(y, ax0, ax1, colour, value, painted)

    def fill_circle(
        self,
        cx: float,
        cy: float,
        r: float,
        rgb: Sequence[int],
        object_index: Optional[int] = None,
    ) -> None:
        """Paint the pixels whose centres lie within ``r`` of ``(cx, cy)``."""
        colour = _rgb(rgb)
        value, painted = self._target(object_index)
        for y in range(max(0, int(math.floor(cy - r))), min(self.height, int(math.ceil(cy + r)) + 1)):
            dy = y + 0.5 - cy
            if dy * dy > r * r:
                continue
            half = math.sqrt(r * r - dy * dy)
            # pixel x is inside when |x + 0.5 - cx| <= half
            xa = max(0, int(math.ceil(cx - half - 0.5)))
            xb = min(self.width, int(math.floor(cx + half - 0.5)) + 1)
            self._paint_span(y, xa, xb, colour, value, painted)

    def pixel(self, x: int, y: int) -> RGB:
        """The colour at ``(x, y)``."""
        i = (y * self.width + x) * 3
        return (self.rgb[i], self.rgb[i + 1], self.rgb[i + 2])

    def mask_at(self, x: int, y: int) -> int:
        """The mask value at ``(x, y)``: 0, or 1 + the index of the object seen there."""
        return self.mask[y * self.width + x]

    def png(self) -> bytes:
        """The image as an RGB PNG."""
        return png_rgb(self.width, self.height, self.rgb)

    def mask_png(self) -> bytes:
        """The mask as a grayscale PNG: 8 bits when every value fits, else 16."""
        if max(self.mask) <= 255:
            return png_gray8(self.width, self.height, bytes(self.mask.tolist()))
        return png_gray16(self.width, self.height, self.mask)

    def visible(self, object_index: int) -> int:
        """Pixels where the object is what is seen."""
        return self.mask.count(object_index + 1)

    def unoccluded(self, object_index: int) -> int:
        """Pixels the object was painted on, whatever was painted over it later."""
        painted = self._painted.get(object_index)
        return 0 if painted is None else painted.count(1)

    def coverage(self, names: Sequence[str]) -> Dict[str, Dict[str, int]]:
        """``coverage`` of the render result for the objects ``names`` (in task order)."""
        counts = [0] * (len(names) + 1)
        for v in self.mask:
            if v <= len(names):
                counts[v] += 1
        return {
            n: {"visible": counts[i + 1], "unoccluded": self.unoccluded(i)} for i, n in enumerate(names)
        }

    def boxes(self, names: Sequence[str]) -> Dict[str, List[int]]:
        """Per object in view, its mask's box ``[left, lower, right, upper]`` in pixels with
        the origin at the bottom-left corner, inclusive (the protocol's ``boxes``)."""
        w, h = self.width, self.height
        lo: Dict[int, List[int]] = {}
        for i, v in enumerate(self.mask):
            if v == 0 or v > len(names):
                continue
            x, y = i % w, i // w
            b = lo.get(v)
            if b is None:
                lo[v] = [x, y, x, y]
            else:
                if x < b[0]:
                    b[0] = x
                if x > b[2]:
                    b[2] = x
                if y < b[1]:
                    b[1] = y
                if y > b[3]:
                    b[3] = y
        out: Dict[str, List[int]] = {}
        for v, (x0, y0, x1, y1) in sorted(lo.items()):
            out[names[v - 1]] = [x0, h - 1 - y1, x1, h - 1 - y0]
        return out


def _rgb(c: Sequence[int]) -> RGB:
    if len(c) < 3:
        raise ValueError("a colour has three components")
    r, g, b = (int(v) for v in c[:3])
    for v in (r, g, b):
        if not 0 <= v <= 255:
            raise ValueError("colour components are 0-255")
    return (r, g, b)


def render_result(
    canvas: Canvas,
    names: Optional[Sequence[str]] = None,
    coverage: bool = True,
    label_offsets: Optional[Mapping[str, int]] = None,
) -> Dict[str, object]:
    """The result of ``render``: ``width``, ``height``, ``image`` and ``mask`` (base64 PNGs),
    and, when ``names`` (the task's object names, in order) is given and ``coverage`` is true,
    ``coverage`` per object; ``label_offsets`` when given."""
    out: Dict[str, object] = {
        "width": canvas.width,
        "height": canvas.height,
        "image": b64(canvas.png()),
        "mask": b64(canvas.mask_png()),
    }
    if names is not None and coverage:
        out["coverage"] = canvas.coverage(names)
    if label_offsets:
        out["label_offsets"] = {k: int(v) for k, v in label_offsets.items()}
    return out
