"""The soak's own checks on made-up booth folders: each must see the loss it exists to see
(a check that passes everything would let the soak report zeros for a broken daemon)."""
import json
import os
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import booth_state  # noqa: E402


def touch(path, text=""):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        f.write(text)


def frame(out, job, index, lamp, sidecar_lamp=None):
    d = os.path.join(out, job, "frames")
    touch(os.path.join(d, f"{index:02d}_{lamp}.tif"), "img")
    touch(os.path.join(d, f"{index:02d}_{lamp}.json"), json.dumps({"lamp": sidecar_lamp or lamp}))


class FramesTest(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.TemporaryDirectory()
        self.out = self.dir.name

    def tearDown(self):
        self.dir.cleanup()

    def test_exact_frames_pass(self):
        for i, lamp in enumerate(["TOP", "AZ000", "AZ045"], 1):
            frame(self.out, "j", i, lamp)
        self.assertEqual(booth_state.check_frames(self.out, "j", ["TOP", "AZ000", "AZ045"])[:2], (0, 0))

    def test_missing_image_or_sidecar_is_one_lost_frame(self):
        frame(self.out, "j", 1, "TOP")
        frame(self.out, "j", 2, "AZ000")
        os.unlink(os.path.join(self.out, "j", "frames", "02_AZ000.tif"))
        lost, dup, problems = booth_state.check_frames(self.out, "j", ["TOP", "AZ000", "AZ045"])
        self.assertEqual((lost, dup), (2, 0), problems)  # AZ000 half there, AZ045 absent

    def test_lamp_twice_or_foreign_lamp_is_duplicated(self):
        frame(self.out, "j", 1, "TOP")
        frame(self.out, "j", 2, "TOP")
        frame(self.out, "j", 3, "AZ090")
        lost, dup, _ = booth_state.check_frames(self.out, "j", ["TOP"])
        self.assertEqual((lost, dup), (0, 4))  # a second TOP (image + sidecar), AZ090 (both)

    def test_sidecar_naming_another_lamp_is_lost(self):
        frame(self.out, "j", 1, "TOP", sidecar_lamp="AZ000")
        self.assertEqual(booth_state.check_frames(self.out, "j", ["TOP"])[0], 1)

    def test_partial_files_are_temporaries_and_dot_files(self):
        touch(os.path.join(self.out, "j", "frames", ".01_TOP.tmp123_0"))
        touch(os.path.join(self.out, "j", "painting.exr.tmp"))
        touch(os.path.join(self.out, "spool", "incoming", ".late.json"))
        touch(os.path.join(self.out, "j", "preview.png"))
        self.assertEqual(len(booth_state.partial_files([self.out])), 3)


class LedgerTest(unittest.TestCase):
    def write(self, records, tail=""):
        self.f = tempfile.NamedTemporaryFile("w", suffix=".jsonl", delete=False)
        for r in records:
            self.f.write(json.dumps(r) + "\n")
        self.f.write(tail)
        self.f.close()
        return booth_state.Ledger(self.f.name)

    def tearDown(self):
        os.unlink(self.f.name)

    def test_charge_is_the_longer_count_and_open_counts_to_now(self):
        led = self.write([
            {"record": "on", "id": 1, "rig_lamp": 2, "t_unix_ms": 1000},
            {"record": "off", "id": 1, "on_ms": 60.5, "controller_on_ms": 61.0},
            {"record": "on", "id": 2, "rig_lamp": 2, "t_unix_ms": 5000},
            {"record": "off", "id": 2, "on_ms": 40.0, "controller_on_ms": None},
            {"record": "on", "id": 3, "rig_lamp": 4, "t_unix_ms": 9000},
        ], tail='{"record": "off", "id": 3, "on_')  # torn: skipped, so 3 stays open
        self.assertEqual(led.per_lamp_ms(9500), {2: 101.0, 4: 500.0})
        self.assertEqual(led.open_lamp_mask(8000), 1 << 4)
        self.assertEqual(led.open_lamp_mask(9001), 0)  # opened before the fault: not legitimate

    def test_closed_twice_is_seen(self):
        led = self.write([{"record": "on", "id": 7, "rig_lamp": 0, "t_unix_ms": 0},
                          {"record": "off", "id": 7, "on_ms": 1.0},
                          {"record": "off", "id": 7, "on_ms": 1.0}])
        self.assertEqual(led.closed_twice(), [7])


class JournalTimeTest(unittest.TestCase):
    def test_utc_ms(self):
        # 2026-12-21T21:45:52.561Z: 1797889552 s since the epoch (date -u -d ... +%s).
        self.assertEqual(booth_state.utc_ms("2026-12-21T21:45:52.561Z"), 1797889552561)
        self.assertEqual(booth_state.utc_ms("garbage"), 0)


if __name__ == "__main__":
    unittest.main()
