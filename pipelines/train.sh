#!/usr/bin/env bash
# Rebuild every shipped model of radlog from simulated data (each <= 30 min on an idle 2-core CPU, the
# discriminator about an hour).
# Seeds: training worlds 1000-1999, evaluation worlds 0-99 (disjoint). Each section appends its own models.
set -euo pipefail
cd "$(dirname "$0")/.."
W=radlog/models/weights
mkdir -p "$W"

# --- camera: the built-in detector (camera-yolo-v1) and the crop embedding (crop-cnn-v1) -------------------
# 60 worlds (seeds 1000-1029 x parking-lot/street) x 24 frames; held-out AP@0.5 on seeds 0-4 (120 images).
nice -n 10 radlog train camera-detector --seeds 1000-1029 --eval-seeds 0-4 --frames-per-world 24 --epochs 20 \
  --seed 0 --out "$W/camera_detector.pt" --embedding-out "$W/image_embedding.pt"

# --- radar: the YOLO-style RAD detector (radar-yolo-v1) and the 3D-CNN features (radar-3dcnn-v1) -----------
# Simulated radar-only frames (street / parking-lot alternating, 10 s each, every 4th frame); metrics on held-out
# street seeds 0-3 (300 frames, 3004 boxes). The detector: seeds 1000-1047 (3600 frames, 25.5k boxes), 12 epochs
# (~14 min on a busy 2-core CPU, one thread; the neighbour cells of each box centre learn its box too).
# The features: seeds 1000-1023 (1800 frames, 12.9k boxes). Each training ends its schedule within --max-minutes.
RADAR_CACHE="${RADAR_CACHE:-${TMPDIR:-/tmp}/radlog-radar-train-cache}"
nice -n 10 radlog train radar-detector --seeds 1000-1047 --eval-seeds 0-3 --cache "$RADAR_CACHE" \
  --max-minutes 25 --threads 1 --out "$W/radar_detector.pt"
nice -n 10 radlog train radar-features --seeds 1000-1023 --eval-seeds 0-3 --cache "$RADAR_CACHE" \
  --max-minutes 12 --out "$W/radar_features.pt"

# --- matching: the common-feature discriminator (embeddings radar-3dcnn-v1 + crop-cnn-v1: needs the models above)
# Detect logs of parking-lot and street seeds 1000-1039 (8 s each, 80 worlds); the pairs of both kinds of camera
# box, the simulator's silhouettes and the built-in detector's (what calibrate pairs); positives and negatives from
# the simulator's object ids (training labels only); validation on seed 1039 of each scenario, with the detector's
# boxes. The radar objects are the YOLO detector's (needs its weights above). `radlog calibrate` runs the radar
# detector and the detect embeddings this model was trained on. About an hour from nothing on a busy 2-core CPU:
# the 80 simulations, 160 detect logs, then 2.6 M pairs at ~20 s per epoch (measured: 30 min with the captures
# simulated and the parking-lot detect logs at hand; the best validation epoch was the 4th).
DISC_WORK="${DISC_WORK:-${TMPDIR:-/tmp}/radlog-discriminator-train}"
nice -n 10 radlog train discriminator --seeds 1000-1039 --scenarios parking-lot,street --seconds 8 --epochs 60 \
  --threads 2 --radar-detector yolo --radar-features auto --camera-embedding crop-cnn-v1 --camera-boxes labels,builtin \
  --work "$DISC_WORK" --out "$W/discriminator.pt"

# --- the point-pair model (point-model-v1: plain JSON): per class, where the YOLO radar point and the built-in
# camera detector's box centre lie from the object's 3D centre, and their spreads. Detect logs of parking-lot and
# street seeds 1000-1005 (8 s each; the captures are shared with the discriminator's work folder).
PM_WORK="${PM_WORK:-${TMPDIR:-/tmp}/radlog-point-model-train}"
mkdir -p "$PM_WORK"
for s in 1000 1001 1002 1003 1004 1005; do
  for sc in parking-lot street; do
    [ -e "$PM_WORK/$sc-$s" ] || ln -s "$(cd "$DISC_WORK" && pwd)/$sc-$s" "$PM_WORK/$sc-$s"
  done
done
nice -n 10 radlog train point-model --seeds 1000-1005 --scenarios parking-lot,street --seconds 8 \
  --radar-detector yolo --work "$PM_WORK" --out "$W/point_model.json"
