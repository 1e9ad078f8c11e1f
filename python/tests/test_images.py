"""PNG writing and reading, base64, the canvas and render results."""

import random
import struct
import unittest
import zlib

import support  # noqa: F401  (sys.path)
from vispred_env.images import (
    Canvas,
    PngError,
    b64,
    png_gray8,
    png_gray16,
    png_rgb,
    png_rgba,
    read_png,
    render_result,
    unb64,
)


# --- an encoder written independently of vispred_env.images, with every filter type ---------


def _paeth(a, b, c):
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    if pa <= pb and pa <= pc:
        return a
    if pb <= pc:
        return b
    return c


def _filter_row(ftype, row, prev, bpp):
    out = bytearray()
    for i, x in enumerate(row):
        a = row[i - bpp] if i >= bpp else 0
        b = prev[i]
        c = prev[i - bpp] if i >= bpp else 0
        if ftype == 0:
            pred = 0
        elif ftype == 1:
            pred = a
        elif ftype == 2:
            pred = b
        elif ftype == 3:
            pred = (a + b) // 2
        else:
            pred = _paeth(a, b, c)
        out.append((x - pred) % 256)
    return bytes(out)


def make_png(width, height, colour_type, depth, samples, filters):
    """A PNG whose row y uses filter ``filters[y % len(filters)]``; IDAT split in two chunks."""
    channels = {0: 1, 2: 3, 4: 2, 6: 4}[colour_type]
    bpp = channels * depth // 8
    stride = width * bpp
    raw = bytearray()
    prev = bytes(stride)
    for y in range(height):
        row = samples[y * stride : (y + 1) * stride]
        f = filters[y % len(filters)]
        raw.append(f)
        raw += _filter_row(f, row, prev, bpp)
        prev = row
    z = zlib.compress(bytes(raw), 9)
    half = len(z) // 2

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, depth, colour_type, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", ihdr)
        + chunk(b"tEXt", b"Comment\x00made by the test")
        + chunk(b"IDAT", z[:half])
        + chunk(b"IDAT", z[half:])
        + chunk(b"IEND", b"")
    )


def random_bytes(rng, n):
    return bytes(rng.randrange(256) for _ in range(n))


class ReaderFilters(unittest.TestCase):
    def test_every_filter_and_format(self):
        rng = random.Random(5)
        formats = [(0, 8), (0, 16), (2, 8), (4, 8), (6, 8)]
        for ctype, depth in formats:
            channels = {0: 1, 2: 3, 4: 2, 6: 4}[ctype]
            for width, height in ((1, 1), (7, 5), (16, 9)):
                samples = random_bytes(rng, width * height * channels * depth // 8)
                for filters in ([0], [1], [2], [3], [4], [0, 1, 2, 3, 4], [4, 3, 2, 1]):
                    with self.subTest(ctype=ctype, depth=depth, size=(width, height), filters=filters):
                        png = read_png(make_png(width, height, ctype, depth, samples, filters))
                        self.assertEqual((png.width, png.height), (width, height))
                        self.assertEqual((png.color_type, png.bit_depth), (ctype, depth))
                        self.assertEqual(png.samples, samples)

    def test_smooth_gradient_paeth(self):
        # Values where the Paeth predictor picks each of a, b and c somewhere.
        w, h = 12, 12
        samples = bytes(((x * 17 + y * 29 + (x * y) % 7) % 256) for y in range(h) for x in range(w))
        png = read_png(make_png(w, h, 0, 8, samples, [4]))
        self.assertEqual(png.values(), list(samples))

    def test_gray16_values(self):
        vals = [0, 1, 255, 256, 1000, 65535]
        samples = b"".join(struct.pack(">H", v) for v in vals)
        png = read_png(make_png(3, 2, 0, 16, samples, [1, 4]))
        self.assertEqual(png.values(), vals)

    def test_rgb_drops_alpha_and_replicates_gray(self):
        rgba = bytes([1, 2, 3, 4, 5, 6, 7, 8])
        self.assertEqual(read_png(make_png(2, 1, 6, 8, rgba, [0])).rgb(), bytes([1, 2, 3, 5, 6, 7]))
        gray = bytes([9, 10])
        self.assertEqual(read_png(make_png(2, 1, 0, 8, gray, [0])).rgb(), bytes([9, 9, 9, 10, 10, 10]))


class Writer(unittest.TestCase):
    def test_round_trips(self):
        rng = random.Random(1)
        for w, h in ((1, 1), (3, 2), (31, 7)):
            rgb = random_bytes(rng, w * h * 3)
            rgba = random_bytes(rng, w * h * 4)
            gray = random_bytes(rng, w * h)
            g16 = [rng.randrange(65536) for _ in range(w * h)]
            p = read_png(png_rgb(w, h, rgb))
            self.assertEqual((p.width, p.height, p.color_type, p.bit_depth), (w, h, 2, 8))
            self.assertEqual(p.rgb(), rgb)
            p = read_png(png_rgba(w, h, rgba))
            self.assertEqual((p.color_type, p.samples), (6, rgba))
            p = read_png(png_gray8(w, h, gray))
            self.assertEqual((p.color_type, p.bit_depth, p.samples), (0, 8, gray))
            p = read_png(png_gray8(w, h, list(gray)))
            self.assertEqual(p.samples, gray)
            p = read_png(png_gray16(w, h, g16))
            self.assertEqual((p.color_type, p.bit_depth), (0, 16))
            self.assertEqual(p.values(), g16)

    def test_writer_output_is_standard(self):
        data = png_rgb(2, 1, bytes([255, 0, 0, 0, 255, 0]))
        self.assertTrue(data.startswith(b"\x89PNG\r\n\x1a\n"))
        self.assertEqual(data[12:16], b"IHDR")
        self.assertEqual(struct.unpack(">IIBBBBB", data[16:29]), (2, 1, 8, 2, 0, 0, 0))
        self.assertTrue(data.endswith(b"IEND\xaeB`\x82"))

    def test_bad_sizes(self):
        with self.assertRaises(ValueError):
            png_rgb(2, 2, bytes(11))
        with self.assertRaises(ValueError):
            png_gray8(0, 1, b"")


class ReaderErrors(unittest.TestCase):
    def setUp(self):
        self.good = png_gray8(2, 2, bytes([1, 2, 3, 4]))

    def test_signature(self):
        with self.assertRaises(PngError):
            read_png(b"GIF89a" + self.good[6:])

    def test_crc(self):
        bad = bytearray(self.good)
        bad[20] ^= 1  # inside IHDR's body
        with self.assertRaises(PngError):
            read_png(bytes(bad))

    def test_truncated(self):
        with self.assertRaises(PngError):
            read_png(self.good[:-12])
        with self.assertRaises(PngError):
            read_png(self.good[:30])

    def test_unsupported(self):
        def chunk(tag, data):
            return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

        for depth, ctype, interlace in ((8, 3, 0), (8, 0, 1), (4, 0, 0), (16, 2, 0)):
            ihdr = struct.pack(">IIBBBBB", 2, 2, depth, ctype, 0, 0, interlace)
            data = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\x00" * 20)) + chunk(b"IEND", b"")
            with self.subTest(depth=depth, ctype=ctype, interlace=interlace), self.assertRaises(PngError):
                read_png(data)

    def test_bad_filter_type(self):
        data = make_png(2, 1, 0, 8, bytes([1, 2]), [0])
        # Re-encode with filter byte 5.
        def chunk(tag, d):
            return struct.pack(">I", len(d)) + tag + d + struct.pack(">I", zlib.crc32(tag + d) & 0xFFFFFFFF)

        ihdr = struct.pack(">IIBBBBB", 2, 1, 8, 0, 0, 0, 0)
        bad = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\x05\x01\x02")) + chunk(b"IEND", b"")
        self.assertEqual(read_png(data).samples, bytes([1, 2]))
        with self.assertRaises(PngError):
            read_png(bad)


class Base64(unittest.TestCase):
    def test_round_trip(self):
        data = bytes(range(256))
        self.assertEqual(unb64(b64(data)), data)
        self.assertIsInstance(b64(data), str)

    def test_invalid(self):
        for text in ("not base64!", "abc", "\u00e9\u00e9\u00e9\u00e9"):
            with self.subTest(text=text), self.assertRaises(ValueError):
                unb64(text)


class CanvasTests(unittest.TestCase):
    def test_rect_paints_rgb_and_mask_with_clipping(self):
        c = Canvas(6, 4, (10, 20, 30))
        c.fill_rect(-2, 1, 3, 10, (255, 0, 0), object_index=0)
        self.assertEqual(c.pixel(0, 0), (10, 20, 30))
        self.assertEqual(c.mask_at(0, 0), 0)
        self.assertEqual(c.pixel(2, 3), (255, 0, 0))
        self.assertEqual(c.mask_at(2, 3), 1)
        self.assertEqual(c.mask_at(3, 3), 0)  # x1 is exclusive
        self.assertEqual(c.visible(0), 3 * 3)

    def test_later_paint_covers_and_none_clears_the_mask(self):
        c = Canvas(8, 8)
        c.fill_rect(0, 0, 8, 8, (0, 0, 255), 0)
        c.fill_rect(2, 2, 6, 6, (0, 255, 0), 1)
        c.fill_rect(0, 0, 8, 1, (9, 9, 9))  # scenery in front of object 0
        self.assertEqual(c.mask_at(3, 3), 2)
        self.assertEqual(c.mask_at(0, 0), 0)
        cov = c.coverage(["back", "front"])
        self.assertEqual(cov["front"], {"visible": 16, "unoccluded": 16})
        self.assertEqual(cov["back"], {"visible": 64 - 16 - 8, "unoccluded": 64})

    def test_circle(self):
        c = Canvas(11, 11)
        c.fill_circle(5.5, 5.5, 3, (1, 2, 3), 2)
        self.assertEqual(c.mask_at(5, 5), 3)
        self.assertEqual(c.mask_at(5, 2), 3)
        self.assertEqual(c.mask_at(5, 1), 0)
        self.assertEqual(c.mask_at(2, 2), 0)
        n = c.visible(2)
        self.assertTrue(20 <= n <= 36, n)  # about pi * 9

    def test_boxes_use_a_bottom_left_origin(self):
        c = Canvas(10, 5)
        c.fill_rect(1, 0, 3, 2, (1, 1, 1), 0)  # top rows 0-1, columns 1-2
        self.assertEqual(c.boxes(["a"]), {"a": [1, 3, 2, 4]})

    def test_render_result(self):
        c = Canvas(5, 3)
        c.fill_rect(0, 0, 2, 3, (200, 0, 0), 1)
        r = render_result(c, ["a", "b"], label_offsets={"b": 4})
        self.assertEqual((r["width"], r["height"]), (5, 3))
        img = read_png(unb64(r["image"]))
        self.assertEqual((img.width, img.height, img.color_type), (5, 3, 2))
        mask = read_png(unb64(r["mask"]))
        self.assertEqual((mask.color_type, mask.bit_depth), (0, 8))
        self.assertEqual(mask.values(), [2, 2, 0, 0, 0] * 3)
        self.assertEqual(r["coverage"], {"a": {"visible": 0, "unoccluded": 0}, "b": {"visible": 6, "unoccluded": 6}})
        self.assertEqual(r["label_offsets"], {"b": 4})
        self.assertNotIn("coverage", render_result(c))

    def test_many_objects_make_a_16_bit_mask(self):
        c = Canvas(300, 1)
        for i in range(300):
            c.fill_rect(i, 0, i + 1, 1, (0, 0, 0), i)
        mask = read_png(c.mask_png())
        self.assertEqual(mask.bit_depth, 16)
        self.assertEqual(mask.values(), list(range(1, 301)))


if __name__ == "__main__":
    unittest.main()
