"""Draw the README's demo picture: radar detections projected into a camera image through the estimated extrinsic.

    python pipelines/demo_picture.py CALIBRATE_LOG.mcap EXTRINSIC.json OUT.png [--frame-index K]

``CALIBRATE_LOG.mcap`` is the log ``radlog calibrate -o`` (or ``radlog demo --out-dir DIR``: ``DIR/calibrate.mcap``)
writes; it holds /camera/image, /camera/calibration, /radar/detections and /calib/pairs.  The picture shows, on
the image nearest the K-th radar frame that has matched pairs: every radar detection projected through the
estimated T_camera_radar (circles) and, for each matched pair, a line from the pixel the camera side chose to
the projected radar point.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from radlog.export.views import project_radar_px
from radlog.geometry.extrinsic_io import load_extrinsic
from radlog.logio.reader import open_log
from radlog.logio.timeconv import timestamp_to_ns
from radlog.logio.topics import Topic
from radlog.vision.intrinsics import from_foxglove_calibration


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("log")
    parser.add_argument("extrinsic")
    parser.add_argument("out")
    parser.add_argument("--frame-index", type=int, default=40, help="which frame with pairs to draw")
    args = parser.parse_args()

    ext = load_extrinsic(args.extrinsic)
    intr = None
    images: dict[int, bytes] = {}
    detections: dict[int, np.ndarray] = {}
    pairs: list[tuple[int, np.ndarray, np.ndarray]] = []
    topics = {Topic.CAMERA_IMAGE, Topic.CAMERA_CALIBRATION, Topic.RADAR_DETECTIONS, Topic.CALIB_PAIRS}
    with open_log(args.log) as log:
        for msg in log.messages(topics):
            m = msg.decode()
            if msg.topic == Topic.CAMERA_CALIBRATION and intr is None:
                intr = from_foxglove_calibration(m)
            elif msg.topic == Topic.CAMERA_IMAGE:
                images[msg.log_time_ns] = bytes(m.data)
            elif msg.topic == Topic.RADAR_DETECTIONS:
                detections[msg.log_time_ns] = np.array([[d.x, d.y, d.z] for d in m.detections], dtype=np.float64)
            elif msg.topic == Topic.CALIB_PAIRS:
                used = [p for p in m.pairs if not p.cut_by]  # the correspondences
                pts = np.array(
                    [[p.radar_x, p.radar_y, p.radar_z if p.HasField("radar_z") else np.nan] for p in used],
                    dtype=np.float64,
                )
                uv = np.array([[p.u, p.v] for p in used], dtype=np.float64)
                if len(pts):
                    pairs.append((timestamp_to_ns(m.timestamp), pts, uv))
    if intr is None or not images or not pairs:
        raise SystemExit(f"{args.log}: needs /camera/calibration, /camera/image and /calib/pairs")

    t_ns, pts, uv = pairs[min(args.frame_index, len(pairs) - 1)]
    image_times = np.array(sorted(images))
    t_img = int(image_times[np.argmin(np.abs(image_times - t_ns))])
    image = cv2.imdecode(np.frombuffer(images[t_img], np.uint8), cv2.IMREAD_COLOR)
    det_times = np.array(sorted(detections))
    t_det = int(det_times[np.argmin(np.abs(det_times - t_ns))])

    all_uv, ok = project_radar_px(detections[t_det], ext.R, ext.t_m, intr)
    for u, v in all_uv[ok]:
        cv2.circle(image, (round(u), round(v)), 9, (0, 200, 255), 2, cv2.LINE_AA)
    pair_uv, pair_ok = project_radar_px(pts, ext.R, ext.t_m, intr)
    for (u, v), (pu, pv), good in zip(uv, pair_uv, pair_ok, strict=True):
        cv2.drawMarker(image, (round(u), round(v)), (60, 255, 60), cv2.MARKER_CROSS, 22, 3)
        if good:
            cv2.line(image, (round(u), round(v)), (round(pu), round(pv)), (255, 255, 255), 2, cv2.LINE_AA)
            cv2.circle(image, (round(pu), round(pv)), 6, (0, 0, 255), -1, cv2.LINE_AA)
    legend = [
        ("radar detections projected through the estimated extrinsic", (0, 200, 255)),
        ("matched pixel (camera side of a pair)", (60, 255, 60)),
        ("its radar point, projected", (0, 0, 255)),
    ]
    for i, (text, color) in enumerate(legend):
        cv2.putText(image, text, (20, 40 + 34 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.9, color, 2, cv2.LINE_AA)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    small = cv2.resize(image, (image.shape[1] * 2 // 3, image.shape[0] * 2 // 3), interpolation=cv2.INTER_AREA)
    if not cv2.imwrite(args.out, small):
        raise SystemExit(f"{args.out}: cannot write")


if __name__ == "__main__":
    main()
