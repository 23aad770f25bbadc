"""The soak's booth on disk: a small simulated painting, the camera's view of it and a
calibration bundle made from the simulator's own lamps, white boards and dark frame.

The same booth the daemon's integration tests build in C++ (tests/daemon/daemon_fixture.cpp),
made here through the CLI: `impasto simulate` renders the painting, its white boards and its
dark frame; the light file and the linearity file state the simulator's lamps and levels (at
160x120 `calibrate lights` finds no spheres: run_demo.sh measured it needs W >= 512);
`impasto calibrate white` and `impasto calibrate bundle` do the rest as a technician would.
"""
import json
import os
import subprocess


class SetupError(RuntimeError):
    pass


def run_logged(cmd, log_path, cwd=None):
    """Runs cmd with its output in log_path; a failure raises naming the command and the log."""
    with open(log_path, "w") as log:
        rc = subprocess.call(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=cwd)
    if rc != 0:
        with open(log_path) as f:
            tail = "".join(f.readlines()[-20:])
        raise SetupError(f"{' '.join(cmd)} exited {rc} (log {log_path}):\n{tail}")


def write_lights_json(manifest, width, height, path):
    """The light file `calibrate lights` would write, from the simulator's lamp table."""
    lamps = []
    for fr in manifest["frames"]:
        lamp = fr["lamp"]
        lamps.append({"name": lamp["name"], "direction": lamp["direction"],
                      "position_mm": lamp.get("position_mm"), "rms_residual_mm": 0.0,
                      "max_residual_mm": 0.0, "direction_spread_deg": 0.0,
                      "note": "from the simulator's lamp table (soak)", "spheres": []})
    doc = {"format": "impasto-lights", "format_version": 1,
           "frame": "canvas: origin at the canvas centre, x right, y up, z toward the camera, mm",
           "camera": {"width_px": width, "height_px": height,
                      "pixel_pitch_mm": manifest["pixel_pitch_mm"],
                      "camera_distance_mm": manifest["camera_distance_mm"],
                      "cx_px": (width - 1) / 2.0, "cy_px": (height - 1) / 2.0},
           "sphere_diameter_mm": 25.4, "lamps": lamps}
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)


def write_linearity_json(manifest, path):
    """The simulator's camera is linear to its white level: the levels are its manifest's."""
    black = manifest["black_level"]
    doc = {"format": "impasto-linearity", "format_version": 1,
           "white_level": manifest["white_level"], "black_level": black,
           "black_per_channel": [black, black, black], "black_source": "simulator manifest",
           "channels": [], "frames": [], "linear_frames": 0}
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)


def build_booth(impasto, work, size, seed):
    """Makes work/stack, work/camera and work/bundles; returns the bundle's lamp names in
    order (bundle lamp k is controller lamp k)."""
    width, height = (int(v) for v in size.split("x"))
    logs = os.path.join(work, "logs")
    os.makedirs(logs, exist_ok=True)
    stack = os.path.join(work, "stack")
    run_logged([impasto, "simulate", "--out", stack, "--size", size, "--seed", str(seed)],
               os.path.join(logs, "simulate.log"))
    with open(os.path.join(stack, "manifest.json")) as f:
        manifest = json.load(f)
    if len(manifest.get("frames", [])) != 9 or len(manifest.get("white", [])) != 9:
        raise SetupError(f"{stack}/manifest.json: expected 9 lamp frames and 9 white boards")
    # What the camera sees: the closed-loop sim camera returns lamp k's frame while the
    # controller lights lamp k and the dark frame while none is lit; no white boards.
    camera = os.path.join(work, "camera")
    os.makedirs(camera)
    for name in ("frames", "dark.tif", "camera.csv", "illuminant.csv"):
        os.symlink(os.path.join(stack, name), os.path.join(camera, name))
    cam_manifest = dict(manifest)
    cam_manifest.pop("white", None)
    with open(os.path.join(camera, "manifest.json"), "w") as f:
        json.dump(cam_manifest, f, indent=1)
    # The white boards as `calibrate white` takes them: <lamp>@<k>.tif and dark@<k>.tif.
    cal = os.path.join(work, "calibration")
    boards = os.path.join(cal, "boards")
    os.makedirs(boards)
    for fr, white in zip(manifest["frames"], manifest["white"]):
        os.symlink(os.path.join(stack, white), os.path.join(boards, fr["lamp"]["name"] + "@0.tif"))
    os.symlink(os.path.join(stack, manifest["dark"]), os.path.join(boards, "dark@0.tif"))
    write_lights_json(manifest, width, height, os.path.join(cal, "lights.json"))
    write_linearity_json(manifest, os.path.join(cal, "linearity.json"))
    run_logged([impasto, "calibrate", "white", "--frames", boards, "--out", os.path.join(cal, "white"),
                "--white-level", str(manifest["white_level"])], os.path.join(logs, "calibrate_white.log"))
    # Lux per code value: a stated booth constant (as run_demo.sh), so every exposure has a dose.
    run_logged([impasto, "calibrate", "bundle", "--lights", os.path.join(cal, "lights.json"),
                "--white", os.path.join(cal, "white"), "--linearity", os.path.join(cal, "linearity.json"),
                "--camera", os.path.join(stack, "camera.csv"),
                "--illuminant", os.path.join(stack, "illuminant.csv"),
                "--white-reflectance", str(manifest.get("white_reflectance", 1.0)),
                "--lux-per-code", "0.1", "--out", os.path.join(work, "bundles")],
               os.path.join(logs, "calibrate_bundle.log"))
    return [fr["lamp"]["name"] for fr in manifest["frames"]]
