"""EAN-13 codes: check digits, printed labels (python-barcode) and decoding (zxing-cpp, OpenCV).

Seed 002 (Klingbeil et al. 2011, section III-B): every image of the item is "additionally
rotated in the image plane in increments of 45 degrees and then scanned", and the search runs
"in a parallel pipelined fashion in which planar rotation and barcode finding are run
simultaneously on different CPU cores" (footnote 2). :class:`DecodePool` is that pool: one
task per (view, image rotation), run on worker processes (``concurrent.futures``), two
decoders per task (zxing-cpp and OpenCV's ``cv2.barcode.BarcodeDetector``, as DESIGN.md's
checkout notes measured: zxing-cpp reads more views, OpenCV some others).

A decoded text counts only if it is a valid EAN-13 (13 digits, right check digit); the
symbology's own check digit is what keeps a misread from being reported as a code.

Which decoder runs at which rotation: the paper's reader needed the bars "in a particular
orientation", hence the rotations. zxing-cpp is such a reader when its own ``try_rotate``
is off (it then scans rows only), so it reads every one of the rotated images. OpenCV's
detector localises a code at any angle by itself, so it reads the rotations below 90
degrees only (0 and 45 with the default step): at 90, 180, 270 it would see the same
image again. This is :data:`OPENCV_MAX_ROTATION`; it cuts the decode cost about in half.

zxing-cpp's ``try_invert`` (light bars on dark) and ``try_downscale`` (also scan the image
shrunk, for codes of many pixels per module) are off: the printed labels are dark on light
and the 2 MP camera gives them about 3 pixels per module. Measured on 126 scan views of dev
seed 7 (6 with a readable label): the same views and rotations read, zxing's time per view
148 -> 98 ms (4 rotations, load average 13).

Which rotations: ``0, step, 2 step, ... < 180`` (:data:`ROTATION_SPAN`). An image turned by
r + 180 holds the same scan lines as at r, backwards, and zxing-cpp decodes an EAN-13 row in
either direction (measured: a label reads at 0 and 180, at no other multiple of 45), so the
half turn beyond 180 reads nothing new; :func:`~jaxgrasp.checkout.pipeline.confirmed_codes`
already counts r and r + 180 as one read. The paper's 45-degree increment is kept; the cut
halves the zxing tasks per view (measured time in experiments/seed002_checkout.py).
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import io
import os

import numpy as np

__all__ = [
    "DECODERS",
    "OPENCV_MAX_ROTATION",
    "DecodePool",
    "Detection",
    "decode_image",
    "decode_rotations",
    "ean13_check_digit",
    "ean13_from_prefix",
    "is_valid_ean13",
    "label_image",
    "rotate_image",
    "rotation_angles",
    "ROTATION_SPAN",
]

DECODERS = ("zxing", "opencv")
OPENCV_MAX_ROTATION = 90.0  # OpenCV reads the rotations below this (it is angle-invariant)
ROTATION_SPAN = 180.0  # rotations r and r + 180 read the same rows backwards


def rotation_angles(step_degrees: float) -> list[float]:
    """The in-plane rotations decoded per image: ``0, step, ... < ROTATION_SPAN``."""
    return [float(a) for a in np.arange(0.0, ROTATION_SPAN, step_degrees)]


def ean13_check_digit(first12: str) -> int:
    """The EAN-13 check digit of the first 12 digits (weights 1, 3, 1, 3, ... from the left)."""
    if not isinstance(first12, str) or len(first12) != 12 or not first12.isdigit():
        raise ValueError(f"first12 must be a string of 12 digits, got {first12!r}")
    total = sum(int(c) * (3 if i % 2 else 1) for i, c in enumerate(first12))
    return (10 - total % 10) % 10


def is_valid_ean13(code: str) -> bool:
    """Whether ``code`` is 13 digits whose last one is the check digit of the first 12."""
    return (isinstance(code, str) and len(code) == 13 and code.isdigit()
            and ean13_check_digit(code[:12]) == int(code[12]))


def ean13_from_prefix(first12: str) -> str:
    """The full 13-digit code (the 12 digits and their check digit)."""
    return first12 + str(ean13_check_digit(first12))


def label_image(code: str, *, module_mm: float = 0.33, bar_height_mm: float = 12.0,
                dpi: int = 300) -> tuple[np.ndarray, tuple[float, float]]:
    """The printed EAN-13 label of ``code`` (python-barcode's ImageWriter), as RGB pixels.

    Args:
      code: a valid 13-digit EAN-13.
      module_mm: width of one module (narrowest bar), mm; 0.33 is the nominal size (100 %
        magnification), the standard allows 0.264 (80 %) to 0.66 (200 %).
      bar_height_mm: height of the bars, mm (nominal 22.85; short labels are common on
        small items).
      dpi: print resolution of the texture.

    Returns:
      (``[H, W, 3]`` uint8 image, row 0 at the top; (width, height) of the label in metres).
    """
    if not is_valid_ean13(code):
        raise ValueError(f"code must be a valid EAN-13 (13 digits, check digit), got {code!r}")
    if not (0.2 <= module_mm <= 0.7):
        raise ValueError(f"module_mm must be in [0.2, 0.7] (EAN-13 80-200 %), got {module_mm}")
    if not (bar_height_mm > 2.0):
        raise ValueError(f"bar_height_mm must be > 2, got {bar_height_mm}")
    import barcode
    from barcode.writer import ImageWriter
    from PIL import Image

    symbol = barcode.get("ean13", code[:12], writer=ImageWriter())
    if symbol.get_fullcode() != code:  # python-barcode recomputes the check digit
        raise ValueError(f"code {code!r}: python-barcode made {symbol.get_fullcode()!r}")
    buf = io.BytesIO()
    symbol.write(buf, options=dict(module_width=module_mm, module_height=bar_height_mm,
                                   quiet_zone=11 * module_mm, font_size=7, text_distance=2.5,
                                   dpi=dpi, background="white", foreground="black"))
    image = np.asarray(Image.open(io.BytesIO(buf.getvalue())).convert("RGB"), np.uint8)
    h, w = image.shape[:2]
    return image.copy(), (w / dpi * 0.0254, h / dpi * 0.0254)


def rotate_image(image: np.ndarray, degrees: float) -> np.ndarray:
    """``image`` rotated in its plane by ``degrees`` about its centre, canvas grown to fit."""
    import cv2

    if degrees % 360 == 0:
        return image
    if degrees % 90 == 0:
        return np.ascontiguousarray(np.rot90(image, int(degrees // 90) % 4))
    h, w = image.shape[:2]
    rot = cv2.getRotationMatrix2D((w / 2, h / 2), degrees, 1.0)
    c, s = abs(rot[0, 0]), abs(rot[0, 1])
    nw, nh = int(h * s + w * c), int(h * c + w * s)
    rot[0, 2] += nw / 2 - w / 2
    rot[1, 2] += nh / 2 - h / 2
    return cv2.warpAffine(image, rot, (nw, nh), flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=255)


@dataclasses.dataclass(frozen=True)
class Detection:
    """One decoded barcode: its text, which decoder read it, at which image rotation."""

    text: str
    decoder: str
    rotation: float


_OPENCV_DETECTOR = None


def _opencv_detector():
    global _OPENCV_DETECTOR
    if _OPENCV_DETECTOR is None:
        import cv2

        _OPENCV_DETECTOR = cv2.barcode.BarcodeDetector()
    return _OPENCV_DETECTOR


def decode_image(gray: np.ndarray, *, decoders: tuple[str, ...] = DECODERS,
                 rotation: float = 0.0) -> list[Detection]:
    """Valid EAN-13 codes read in one grey image by each decoder (no rotation applied here)."""
    found: list[Detection] = []
    for name in decoders:
        if name == "zxing":
            import zxingcpp

            for r in zxingcpp.read_barcodes(gray, formats=zxingcpp.BarcodeFormat.EAN13,
                                            try_rotate=False, try_invert=False,
                                            try_downscale=False):
                if is_valid_ean13(r.text):
                    found.append(Detection(r.text, "zxing", rotation))
        elif name == "opencv":
            ok, texts, types, _ = _opencv_detector().detectAndDecodeWithType(gray)
            if ok:
                for text, kind in zip(texts, types):
                    if kind == "EAN_13" and is_valid_ean13(text):
                        found.append(Detection(text, "opencv", rotation))
        else:
            raise ValueError(f"decoders: unknown decoder {name!r}; known: {DECODERS}")
    return found


def _to_gray(image: np.ndarray) -> np.ndarray:
    import cv2

    image = np.asarray(image)
    if image.ndim == 3:
        return cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY)
    if image.ndim != 2:
        raise ValueError(f"image must be [H, W] or [H, W, 3], got shape {image.shape}")
    return image


def _rotation_task(gray: np.ndarray, degrees: float, decoders: tuple[str, ...]):
    """Worker: rotate then decode (one task of the pool); OpenCV only below
    :data:`OPENCV_MAX_ROTATION` (see the module docstring)."""
    use = tuple(d for d in decoders if d != "opencv" or degrees % 360 < OPENCV_MAX_ROTATION)
    return decode_image(rotate_image(gray, degrees), decoders=use, rotation=degrees)


def decode_rotations(image: np.ndarray, *, step_degrees: float = 45.0,
                     decoders: tuple[str, ...] = DECODERS,
                     stop_at_first: bool = True) -> list[Detection]:
    """Decodes ``image`` at every in-plane rotation of :func:`rotation_angles` (serially).

    Args:
      image: ``[H, W, 3]`` RGB or ``[H, W]`` grey uint8.
      step_degrees: the rotation increment (the paper's 45 degrees).
      decoders: subset of :data:`DECODERS`.
      stop_at_first: return after the first rotation at which a code was read.
    """
    if not (0 < step_degrees <= 360):
        raise ValueError(f"step_degrees must be in (0, 360], got {step_degrees}")
    gray = _to_gray(image)
    found: list[Detection] = []
    for degrees in rotation_angles(step_degrees):
        found += _rotation_task(gray, degrees, tuple(decoders))
        if found and stop_at_first:
            break
    return found


class DecodePool:
    """The paper's parallel barcode search: (rotation, decode) tasks on worker processes.

    Use as a context manager. ``workers=0`` decodes in the calling process (tests, or one
    core). Worker processes are started with ``spawn`` (safe next to JAX's and EGL's
    threads) and reused for every view of a run.

    Args:
      workers: number of worker processes (default: the CPU count).
      step_degrees: in-plane rotation increment.
      decoders: subset of :data:`DECODERS`.
    """

    def __init__(self, *, workers: int | None = None, step_degrees: float = 45.0,
                 decoders: tuple[str, ...] = DECODERS):
        if workers is None:
            workers = os.cpu_count() or 1
        if not isinstance(workers, int) or workers < 0:
            raise ValueError(f"workers must be an int >= 0, got {workers!r}")
        if not (0 < step_degrees <= 360):
            raise ValueError(f"step_degrees must be in (0, 360], got {step_degrees}")
        for name in decoders:
            if name not in DECODERS:
                raise ValueError(f"decoders: unknown decoder {name!r}; known: {DECODERS}")
        self.workers = workers
        self.step_degrees = float(step_degrees)
        self.decoders = tuple(decoders)
        self._executor = None

    def __enter__(self) -> DecodePool:
        if self.workers > 0:
            import multiprocessing

            self._executor = concurrent.futures.ProcessPoolExecutor(
                max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"))
            # Start every worker and import the decoders now (about 6 s on 2 loaded cores),
            # not inside the first trial's decode wait.
            blank = np.full((32, 32), 255, np.uint8)
            for f in [self._executor.submit(_rotation_task, blank, 0.0, self.decoders)
                      for _ in range(self.workers)]:
                f.result()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Shuts the worker processes down."""
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None

    def submit(self, image: np.ndarray) -> list[concurrent.futures.Future]:
        """Queues one task per rotation of ``image``; each future gives a list of
        :class:`Detection` (the caller goes on simulating and rendering meanwhile: the
        paper's pipelining). Without workers the tasks run now and the futures are done."""
        gray = _to_gray(image)
        angles = rotation_angles(self.step_degrees)
        if self._executor is None:
            futures = []
            for a in angles:
                f: concurrent.futures.Future = concurrent.futures.Future()
                f.set_result(_rotation_task(gray, a, self.decoders))
                futures.append(f)
            return futures
        return [self._executor.submit(_rotation_task, gray, a, self.decoders) for a in angles]

    def decode(self, image: np.ndarray) -> list[Detection]:
        """Every detection in ``image`` over all rotations (all tasks run; order: rotation)."""
        gray = _to_gray(image)
        angles = rotation_angles(self.step_degrees)
        if self._executor is None:
            results = [_rotation_task(gray, a, self.decoders) for a in angles]
        else:
            futures = [self._executor.submit(_rotation_task, gray, a, self.decoders)
                       for a in angles]
            results = [f.result() for f in futures]
        return [d for r in results for d in r]
