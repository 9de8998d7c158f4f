"""The take folder: what a calibrated rig records (and, for a studio render, the ground truth).

One layout, one type (:class:`Take`), one reader (:func:`read_take`). The studio writes take
folders (:func:`fasttrack.studio.take.write_take`); the tracker only reads them, and needs nothing
of the studio to do so. Layout::

    <take>/rig.json                rig name, fps, image size, cameras (size, grey flag, calibration
                                   paths), and the writer's "take" block (frames, source, seed, ...)
    <take>/calibration/<cam>.cal   HumanEva-style text (fasttrack.vision.calibration), and <cam>.json
                                   (OpenCV); rig.json names the file each camera is read from
    <take>/video/<cam>.avi         one video per camera (grey cameras single-channel)
    <take>/background/<cam>.avi    background plates: frames of the empty scene
    <take>/truth.h5                optional ground truth (:mod:`fasttrack.take.truth`)

A user's own recording is a folder laid out the same way without ``truth.h5``. Cameras follow
:mod:`fasttrack.vision.camera` (world Z up, mm; 0-based pixels); the rig-file format is
:mod:`fasttrack.take.rig`.
"""
from .folder import (BACKGROUND_DIR, CALIBRATION_DIR, RIG_FILE, VIDEO_DIR, Take, calibration_paths, plate_path,
                     read_take, read_video, rig_document, video_path)
from .rig import Rig, read_rig_file
from .truth import TRUTH_FILE, Truth, read_truth, write_truth

__all__ = ["Take", "read_take", "read_video", "Truth", "read_truth", "write_truth", "Rig", "read_rig_file",
           "rig_document", "video_path", "plate_path", "calibration_paths", "RIG_FILE", "TRUTH_FILE", "VIDEO_DIR",
           "BACKGROUND_DIR", "CALIBRATION_DIR"]
