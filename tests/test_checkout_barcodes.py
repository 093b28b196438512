"""EAN-13 check digits, printed labels and decoding (zxing-cpp, OpenCV) of jaxgrasp.checkout."""

import numpy as np
import pytest

from jaxgrasp.checkout import barcodes
from jaxgrasp.checkout.items import ITEMS, get_item


def _check_digit_reference(first12: str) -> int:
    """GS1's rule written out: odd positions (1-based) weight 1, even positions weight 3."""
    odd = sum(int(first12[i]) for i in range(0, 12, 2))
    even = sum(int(first12[i]) for i in range(1, 12, 2))
    return (10 - (odd + 3 * even) % 10) % 10


@pytest.mark.parametrize("code", ["4006381333931", "5901234123457", "9780201379624",
                                  "0012345678905"])
def test_known_codes_are_valid(code):
    assert barcodes.is_valid_ean13(code)
    assert barcodes.ean13_check_digit(code[:12]) == int(code[12])
    wrong = code[:12] + str((int(code[12]) + 1) % 10)
    assert not barcodes.is_valid_ean13(wrong)


def test_check_digit_matches_reference():
    rng = np.random.default_rng(0)
    for _ in range(200):
        digits = "".join(str(d) for d in rng.integers(0, 10, 12))
        assert barcodes.ean13_check_digit(digits) == _check_digit_reference(digits)


@pytest.mark.parametrize("bad", ["123", "12345678901a", 123456789012, "1234567890123"])
def test_check_digit_rejects_bad_input(bad):
    with pytest.raises(ValueError, match="first12"):
        barcodes.ean13_check_digit(bad)


def test_label_image_rejects_bad_code_and_size():
    with pytest.raises(ValueError, match="code"):
        barcodes.label_image("4006381333932")
    with pytest.raises(ValueError, match="module_mm"):
        barcodes.label_image("4006381333931", module_mm=0.05)


def test_items_have_distinct_valid_codes():
    codes = [item.code for item in ITEMS]
    assert len(ITEMS) == 10 and len(set(codes)) == 10
    assert all(barcodes.is_valid_ean13(c) for c in codes)
    assert get_item("tums").paper_name == "Tums"
    with pytest.raises(ValueError, match="unknown item"):
        get_item("aspirin")


@pytest.mark.parametrize("item", ITEMS, ids=lambda i: i.name)
def test_every_label_decodes_to_its_own_code(item):
    image, (w, h) = barcodes.label_image(item.code, module_mm=item.label.module_mm,
                                         bar_height_mm=item.label.bar_height_mm)
    # A real label size: 95 modules + quiet zones across, bars at least 7 mm tall.
    assert 0.03 < w < 0.05 and 0.01 < h < 0.03
    # On a sheet around the label, slightly blurred as optics do (OpenCV's detector misses a
    # perfectly sharp label cropped at its edges).
    import cv2

    sheet = cv2.GaussianBlur(np.pad(image[..., 0], 100, constant_values=255), (3, 3), 0)
    found = barcodes.decode_image(sheet)
    # zxing-cpp reads every label; OpenCV's detector is picky about scale on flat synthetic
    # images (it reads some here, the rendered views in tests/test_checkout_regrasp.py).
    assert "zxing" in {d.decoder for d in found}
    assert all(d.text == item.code for d in found)


def test_opencv_reads_a_label():
    import cv2

    image, _ = barcodes.label_image(ITEMS[0].code)
    sheet = cv2.GaussianBlur(np.pad(image[..., 0], 100, constant_values=255), (3, 3), 0)
    found = barcodes.decode_image(sheet, decoders=("opencv",))
    assert [d.text for d in found] == [ITEMS[0].code]


def test_rotated_label_needs_the_45_degree_rotation():
    image, _ = barcodes.label_image(ITEMS[0].code)
    gray = np.pad(image[..., 0], 60, constant_values=255)
    tilted = barcodes.rotate_image(gray, -45.0)
    found = barcodes.decode_rotations(tilted, stop_at_first=False)
    assert found and all(d.text == ITEMS[0].code for d in found)
    assert 45.0 in {d.rotation for d in found}


def test_damaged_or_blank_image_gives_no_code():
    image, _ = barcodes.label_image(ITEMS[1].code)
    gray = np.pad(image[..., 0], 60, constant_values=255)
    assert barcodes.decode_rotations(gray, stop_at_first=False)  # the intact one reads
    damaged = gray.copy()
    w = damaged.shape[1]
    damaged[:, w // 2 - 25:w // 2 + 25] = 255  # the centre guard and digits wiped out
    assert barcodes.decode_rotations(damaged, stop_at_first=False) == []
    assert barcodes.decode_rotations(np.full((200, 300), 255, np.uint8)) == []


def test_pool_matches_serial_decoding():
    image, _ = barcodes.label_image(ITEMS[2].code, module_mm=0.3, bar_height_mm=8.0)
    gray = barcodes.rotate_image(np.pad(image[..., 0], 40, constant_values=255), 90.0)
    with barcodes.DecodePool(workers=0) as pool:
        serial = pool.decode(gray)
    with barcodes.DecodePool(workers=1) as pool:
        parallel = pool.decode(gray)
        futures = pool.submit(gray)
        submitted = [d for f in futures for d in f.result()]
    assert serial == parallel == submitted
    assert serial and all(d.text == ITEMS[2].code for d in serial)


def test_pool_rejects_bad_arguments():
    with pytest.raises(ValueError, match="workers"):
        barcodes.DecodePool(workers=-1)
    with pytest.raises(ValueError, match="decoders"):
        barcodes.DecodePool(decoders=("softek",))
    with pytest.raises(ValueError, match="step_degrees"):
        barcodes.DecodePool(step_degrees=0)


def test_a_code_needs_two_independent_reads():
    from jaxgrasp.checkout.pipeline import confirmed_codes

    true, misread = ITEMS[3].code, "2000001014042"
    det = barcodes.Detection
    reads = [(0, det(true, "opencv", 0.0)), (0, det(true, "zxing", 90.0)),
             (0, det(misread, "zxing", 90.0)), (0, det(misread, "zxing", 270.0))]
    assert confirmed_codes(reads) == {true}  # 90 and 270: the same scan lines backwards
    assert confirmed_codes([(0, det(misread, "zxing", 0.0)), (3, det(misread, "zxing", 0.0))]
                           ) == {misread}  # read again in another view: confirmed
    assert confirmed_codes([]) == set()


def test_the_half_turn_beyond_180_reads_nothing_new():
    """The cut rotations: zxing-cpp reads a label at r + 180 exactly when it reads it at r."""
    assert barcodes.rotation_angles(45.0) == [0.0, 45.0, 90.0, 135.0]
    assert barcodes.rotation_angles(50.0) == [0.0, 50.0, 100.0, 150.0]
    code = barcodes.ean13_from_prefix("200000000404")
    image, _ = barcodes.label_image(code)
    gray = np.pad(barcodes._to_gray(image), 60, constant_values=255)
    for r in (0.0, 45.0, 90.0, 135.0):
        a = barcodes.decode_image(barcodes.rotate_image(gray, r), decoders=("zxing",))
        b = barcodes.decode_image(barcodes.rotate_image(gray, r + 180.0), decoders=("zxing",))
        assert [d.text for d in a] == [d.text for d in b]
    assert {d.text for d in barcodes.decode_rotations(gray, stop_at_first=False)} == {code}
