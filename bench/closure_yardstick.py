#!/usr/bin/python3
"""Loop closures judged by the ground truth and by the depth images, side by side.

A closure's precision is counted against the ground truth's relative pose (within 5 cm and 3
degrees). Where the ground truth is itself an estimate (7-Scenes' KinectFusion poses), a closure
can miss it and still be where the two depth images meet. For each closure this script registers
frame j's depth to frame i's with Open3D 0.16's point-to-plane ICP (not our code), started at the
ground truth's relative pose, and counts the closure correct against that registration too; pairs
the registration cannot judge (little overlap, a sliding direction: depth_yardstick.py's tests)
are counted apart. Printed per robot pair and in all, with the ground truth's own distance from
the depth registrations.

usage: /usr/bin/python3 bench/closure_yardstick.py DATASET_DIR LOOP_CLOSURES.txt [--list]
(--list: print each judged closure that misses the depth registration, with its distances)
"""
import os
import sys

import numpy as np
import yaml

from depth_yardstick import DepthClouds, depth_motion, motion_error, entry_at, read_tum
from open3d_odometry import data_lines, pose_matrix

MAX_TRANSLATION_M = 0.05  # a correct closure: within 5 cm
MAX_ROTATION_DEG = 3.0


def read_closures(path):
    """[(robot_i, stamp_i, robot_j, stamp_j, T_ci_cj)] of a dataset-format loop_closures.txt."""
    return [(v[0], float(v[1]), v[2], float(v[3]), pose_matrix(list(map(float, v[4:11]))))
            for v in data_lines(path)]


def correct(reference, closure):
    t, r = motion_error(reference, closure)
    return t <= MAX_TRANSLATION_M and r <= MAX_ROTATION_DEG


def scaled(error):
    """(cm, deg) of a (m, deg) motion error."""
    return 100 * error[0], error[1]


class Robot:
    def __init__(self, dataset_dir, robot_id):
        self.clouds = DepthClouds(dataset_dir, robot_id)
        self.truth = read_tum(self.clouds.groundtruth)
        self.truth_stamps = sorted(self.truth)
        frame_stamps = [t for t, _ in self.clouds.frames]
        self.frame_of = dict(zip(frame_stamps, range(len(frame_stamps))))
        self.frame_stamps = sorted(frame_stamps)

    def cloud(self, stamp):
        k = entry_at(self.frame_of, self.frame_stamps, stamp)
        if k is None:
            sys.exit("no depth frame at %.6f" % stamp)
        return self.clouds.cloud(k)

    def pose(self, stamp):
        return entry_at(self.truth, self.truth_stamps, stamp)


def print_row(name, c):
    """c: closures, correct against the truth, judged, correct against the depth, truth within."""
    def share(k, n):
        return "%d (%.1f %%)" % (k, 100.0 * k / max(1, n))
    print("%-8s%10d%16s%10d%16s%22s"
          % (name, c[0], share(c[1], c[0]), c[2], share(c[3], c[2]), share(c[4], c[2])))


def main():
    listing = "--list" in sys.argv[1:]
    args = [a for a in sys.argv[1:] if a != "--list"]
    if len(args) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    dataset_dir, closures_path = args
    with open(os.path.join(dataset_dir, "dataset.yaml")) as f:
        manifest = yaml.safe_load(f)
    robots = {str(r["id"]): Robot(dataset_dir, str(r["id"])) for r in manifest["robots"]}
    counts = {}  # pair -> [closures, correct (truth), judged, correct (depth), truth within]
    truth_off, unposed = [], 0
    for ri, si, rj, sj, Z in read_closures(closures_path):
        a, b = robots[ri], robots[rj]
        Ti, Tj = a.pose(si), b.pose(sj)
        if Ti is None or Tj is None:
            unposed += 1
            continue
        truth = np.linalg.inv(Ti) @ Tj
        measured, held = depth_motion(a.cloud(si), b.cloud(sj), truth)
        c = counts.setdefault(ri + "-" + rj, [0, 0, 0, 0, 0])
        c[0] += 1
        c[1] += correct(truth, Z)
        if held:
            c[2] += 1
            c[3] += correct(measured, Z)
            if listing and not correct(measured, Z):
                print("%s %.3f - %s %.3f: %.1f cm, %.2f deg from the depth; %.1f cm, %.2f deg from "
                      "the ground truth" % ((ri, si, rj, sj) + scaled(motion_error(measured, Z))
                                           + scaled(motion_error(truth, Z))))
            c[4] += correct(measured, truth)
            truth_off.append(motion_error(measured, truth))
    print("closures correct within %.0f cm and %.0f deg of the ground truth, and of the depth "
          "images' own registration (Open3D ICP from the ground truth)"
          % (100 * MAX_TRANSLATION_M, MAX_ROTATION_DEG))
    if unposed:
        print("%d closures left out: a frame without a ground-truth pose" % unposed)
    print("%-8s%10s%16s%10s%16s%22s" % ("pair", "closures", "vs truth", "judged", "vs depth",
                                        "truth within depth"))
    total = np.zeros(5, dtype=int)
    for pair in sorted(counts):
        total += counts[pair]
        print_row(pair, counts[pair])
    print_row("all", total)
    if truth_off:
        e = np.array(truth_off)
        print("ground truth against the depth registrations: median %.2f cm, %.2f deg; rms %.2f cm"
              % (100 * np.median(e[:, 0]), np.median(e[:, 1]),
                 100 * np.sqrt(np.mean(e[:, 0] ** 2))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
