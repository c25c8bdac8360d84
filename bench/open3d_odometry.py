#!/usr/bin/python3
"""Odometry benchmark, the anchor's side: Open3D 0.16's RGB-D odometry
(o3d.pipelines.odometry.compute_rgbd_odometry, RGBDOdometryJacobianFromHybridTerm, default
OdometryOption), frame to frame and chained, on one robot of a dataset in our format. Frames are
loaded first; only compute_rgbd_odometry is timed. A frame whose odometry fails keeps the previous
pose (counted; with --prior it moves by the prior's motion instead). Writes OUT_DIR/open3d.txt
(TUM) and OUT_DIR/open3d.json.

usage: /usr/bin/python3 bench/open3d_odometry.py DATASET_DIR OUT_DIR [--robot ID] [--frames N]
                                                 [--prior]
--prior: the robot's own odometry (dataset.yaml's `odometry`) gives each frame's initial guess,
its motion since the frame before, and the first pose, as multimesh's refinement of a dataset's
odometry does; without it each frame starts from no motion and the first pose is the identity.
(Debian's python3-open3d; the pyenv python on PATH has no open3d.) Pin its threads with
OMP_NUM_THREADS=2.
"""
import bisect
import json
import os
import sys
import time

import numpy as np
import open3d as o3d
import yaml

# The depth our side also uses (OdometryOptions::max_depth); Open3D's default truncation is 3 m.
MAX_DEPTH_M = 4.0


def data_lines(path):
    """The whitespace-separated fields of each line of a dataset text file, comments skipped."""
    with open(path) as f:
        for line in f:
            fields = line.split()
            if fields and not fields[0].startswith("#"):
                yield fields


def read_list(path):
    return [(float(v[0]), v[1]) for v in data_lines(path)]


def nearest(stamps, t):
    i = bisect.bisect_left(stamps, t)
    return min((j for j in (i - 1, i) if 0 <= j < len(stamps)), key=lambda j: abs(stamps[j] - t))


def tum_line(stamp, T):
    q = rotation_to_quaternion(T[:3, :3])
    return "%.6f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n" % ((stamp,) + tuple(T[:3, 3]) + tuple(q))


def rotation_to_quaternion(R):
    """(qx, qy, qz, qw) of a rotation matrix (Shepperd's method)."""
    w = np.sqrt(max(0.0, 1 + R[0, 0] + R[1, 1] + R[2, 2])) / 2
    x = np.sqrt(max(0.0, 1 + R[0, 0] - R[1, 1] - R[2, 2])) / 2
    y = np.sqrt(max(0.0, 1 - R[0, 0] + R[1, 1] - R[2, 2])) / 2
    z = np.sqrt(max(0.0, 1 - R[0, 0] - R[1, 1] + R[2, 2])) / 2
    x = np.copysign(x, R[2, 1] - R[1, 2])
    y = np.copysign(y, R[0, 2] - R[2, 0])
    z = np.copysign(z, R[1, 0] - R[0, 1])
    return (x, y, z, w)


def quaternion_to_rotation(qx, qy, qz, qw):
    """The rotation matrix of a quaternion, normalised first (TUM files round to a few digits)."""
    q = np.array([qx, qy, qz, qw], dtype=float)
    norm = np.linalg.norm(q)
    if norm < 1e-9:
        raise ValueError("zero quaternion")
    x, y, z, w = q / norm
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def pose_matrix(values):
    """4x4 pose of the seven numbers tx ty tz qx qy qz qw."""
    T = np.eye(4)
    T[:3, :3] = quaternion_to_rotation(*values[3:7])
    T[:3, 3] = values[:3]
    return T


def load_robot(dataset_dir, robot_id):
    """(robot entry, its camera, its sequence folder) of a dataset; exits naming a missing robot."""
    with open(os.path.join(dataset_dir, "dataset.yaml")) as f:
        manifest = yaml.safe_load(f)
    robot = next((r for r in manifest["robots"] if robot_id is None or str(r["id"]) == robot_id),
                 None)
    if robot is None:
        sys.exit("no robot %s in %s" % (robot_id, dataset_dir))
    return robot, robot.get("camera", manifest["camera"]), os.path.join(dataset_dir,
                                                                        robot["sequence"])


def pinhole(cam):
    return o3d.camera.PinholeCameraIntrinsic(
        int(cam["width"]), int(cam["height"]), cam["fx"], cam["fy"], cam["cx"], cam["cy"])


def read_prior(dataset_dir, robot_id, stamps):
    """The robot's given odometry at each stamp (the nearest pose), as 4x4 matrices."""
    robot, _, _ = load_robot(dataset_dir, robot_id)
    if "odometry" not in robot:
        sys.exit("--prior: robot %s of %s has no odometry" % (robot_id, dataset_dir))
    poses = [(float(v[0]), pose_matrix([float(x) for x in v[1:8]]))
             for v in data_lines(os.path.join(dataset_dir, robot["odometry"]))]
    prior_stamps = [t for t, _ in poses]
    return [poses[nearest(prior_stamps, t)][1] for t in stamps]


def load_frames(dataset_dir, robot_id, max_frames):
    _, cam, seq = load_robot(dataset_dir, robot_id)
    depth = read_list(os.path.join(seq, "depth.txt"))
    rgb = read_list(os.path.join(seq, "rgb.txt"))
    rgb_stamps = [t for t, _ in rgb]
    frames = []
    for t, name in depth[: max_frames or None]:
        c = nearest(rgb_stamps, t)
        color = o3d.io.read_image(os.path.join(seq, rgb[c][1]))
        d = o3d.io.read_image(os.path.join(seq, name))
        frames.append((t, o3d.geometry.RGBDImage.create_from_color_and_depth(
            color, d, depth_scale=float(cam["depth_scale"]), depth_trunc=MAX_DEPTH_M,
            convert_rgb_to_intensity=True)))
    return frames, pinhole(cam)


def main():
    args = sys.argv[1:]
    if len(args) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    dataset_dir, out_dir = args[0], args[1]
    robot_id = args[args.index("--robot") + 1] if "--robot" in args else None
    max_frames = int(args[args.index("--frames") + 1]) if "--frames" in args else 0
    frames, intrinsic = load_frames(dataset_dir, robot_id, max_frames)
    prior = read_prior(dataset_dir, robot_id, [t for t, _ in frames]) if "--prior" in args else None
    option = o3d.pipelines.odometry.OdometryOption()
    jacobian = o3d.pipelines.odometry.RGBDOdometryJacobianFromHybridTerm()
    pose = prior[0].copy() if prior else np.eye(4)
    lines = [tum_line(frames[0][0], pose)]
    failures = 0
    seconds = 0.0
    for k in range(1, len(frames)):
        guess = np.linalg.inv(prior[k - 1]) @ prior[k] if prior else np.eye(4)
        start = time.perf_counter()
        ok, T_prev_cur, _ = o3d.pipelines.odometry.compute_rgbd_odometry(
            frames[k][1], frames[k - 1][1], intrinsic, guess, jacobian, option)
        seconds += time.perf_counter() - start
        if ok:
            pose = pose @ T_prev_cur
        else:
            failures += 1
            if prior:
                pose = pose @ guess  # placed by the prior's motion, as ours places such a frame
        lines.append(tum_line(frames[k][0], pose))
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, "open3d.txt"), "w") as f:
        f.writelines(lines)
    report = {"frames": len(frames), "failures": failures,
              "ms_per_frame": 1000 * seconds / max(1, len(frames) - 1)}
    with open(os.path.join(out_dir, "open3d.json"), "w") as f:
        json.dump(report, f, indent=1)
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
