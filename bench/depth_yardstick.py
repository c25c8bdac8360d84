#!/usr/bin/python3
"""What a robot's depth images say of its motions over 1 s: a yardstick beside the ground truth.

A trajectory's RPE (1 s) against a reference mixes its own error with the reference's. Where the
reference is itself an estimate (7-Scenes' poses are KinectFusion's), the depth images are the
other witness: for pairs of frames 1 s apart, Open3D 0.16's point-to-plane ICP (an implementation
independent of ours) registers the later frame's depth to the earlier one's, started at the ground
truth's relative pose, so that it only moves to where the two depth images agree. The script then
prints, for the ground truth and for each trajectory given, how far its 1 s motion is from the
registered one over the pairs (translation rms and median in cm, rotation rms in degrees), and
beside it the same against the ground truth. A pair's error is RPE's of Sturm et al. (2012, eq. 1)
and of pgo/trajectory_metrics: (registered motion)^-1 (trajectory's motion). (TUM's
evaluate_rpe.py composes the two the other way round, which adds the rotation error times the
motion's length to the translation: 2.600 cm against 2.549 for ours on sevenscenes_1000.)

On exact ground truth (the synthetic default) the ground truth's row is the yardstick's own floor:
what ICP between two depth images 1 s apart gets wrong. A pair is left out (counted) if its
registration pairs less than MIN_FITNESS of the later frame's points, or if the paired surfaces
hold one direction of motion much less than the others (CONDITIONING: the smallest eigenvalue of
the point-to-plane normal matrix over its largest, rotation scaled by the mean depth), where ICP
slides: on robot a of the synthetic default one pair at 0.00057 slid 25.6 cm from the exact
ground truth, the others (0.0016-0.014) moved 0.3-12 mm; every 7-Scenes pair is above 0.006.

usage: /usr/bin/python3 bench/depth_yardstick.py DATASET_DIR [--robot ID] [--step N]
                        [NAME=TRAJECTORY.txt ...]
"""
import os
import sys

import numpy as np
import open3d as o3d

from open3d_odometry import (MAX_DEPTH_M, data_lines, load_robot, nearest, pinhole, pose_matrix,
                             read_list)

VOXEL_M = 0.01  # clouds are thinned to one point per 1 cm voxel before ICP
NORMAL_RADIUS_M = 0.05
GATES_M = (0.05, 0.02, 0.01)  # ICP's correspondence distance, coarse to fine
MIN_FITNESS = 0.3
MIN_CONDITIONING = 1e-3
DELTA_S = 1.0
STAMP_TOLERANCE_S = 1e-3  # a pose belongs to a frame stamped this close


def read_tum(path):
    """{stamp: 4x4 camera-to-world} of a TUM trajectory file."""
    return {float(v[0]): pose_matrix(list(map(float, v[1:8]))) for v in data_lines(path)}


def entry_at(table, stamps, t):
    """table's entry stamped within STAMP_TOLERANCE_S of t (stamps: its sorted keys), or None."""
    s = stamps[nearest(stamps, t)]
    return table[s] if abs(s - t) <= STAMP_TOLERANCE_S else None


def motion_error(measured, estimated):
    """(translation m, rotation deg) of measured^-1 estimated (Sturm et al. 2012, eq. 1)."""
    E = np.linalg.inv(measured) @ estimated
    angle = np.arccos(np.clip((np.trace(E[:3, :3]) - 1) / 2, -1, 1))
    return np.linalg.norm(E[:3, 3]), np.degrees(angle)


class DepthClouds:
    """The robot's depth frames as thinned clouds with normals, made when first asked for."""

    def __init__(self, dataset_dir, robot_id):
        robot, cam, self.sequence = load_robot(dataset_dir, robot_id)
        if "groundtruth" not in robot:
            sys.exit("robot %s of %s has no ground truth to start the registrations from"
                     % (robot["id"], dataset_dir))
        self.frames = read_list(os.path.join(self.sequence, "depth.txt"))
        self.groundtruth = os.path.join(dataset_dir, robot["groundtruth"])
        self.depth_scale = float(cam["depth_scale"])
        self.intrinsic = pinhole(cam)
        self.cache = {}

    def cloud(self, k):
        if k not in self.cache:
            depth = o3d.io.read_image(os.path.join(self.sequence, self.frames[k][1]))
            c = o3d.geometry.PointCloud.create_from_depth_image(
                depth, self.intrinsic, depth_scale=self.depth_scale, depth_trunc=MAX_DEPTH_M)
            c = c.voxel_down_sample(VOXEL_M)
            c.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=NORMAL_RADIUS_M,
                                                                    max_nn=30))
            self.cache[k] = c
        return self.cache[k]

    def forget_before(self, k):
        for key in [key for key in self.cache if key < k]:
            del self.cache[key]


def register(target, source, start):
    """T_target_source where the source cloud meets the target's surface, from `start`; and the
    share of the source's points it pairs (Open3D's fitness)."""
    T = start
    for gate in GATES_M:
        r = o3d.pipelines.registration.registration_icp(
            source, target, gate, T,
            o3d.pipelines.registration.TransformationEstimationPointToPlane(),
            o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=50))
        T, fitness = r.transformation, r.fitness
    return T, fitness


def conditioning(target, source, T):
    """How evenly the source's points paired on the target's surface at T hold the six motions."""
    pairs = np.asarray(o3d.pipelines.registration.evaluate_registration(
        source, target, GATES_M[-1], T).correspondence_set)
    if len(pairs) < 6:
        return 0.0
    p = np.asarray(source.points)[pairs[:, 0]] @ T[:3, :3].T + T[:3, 3]
    n = np.asarray(target.normals)[pairs[:, 1]]
    J = np.hstack([n, np.cross(p, n) / np.mean(np.linalg.norm(p, axis=1))])
    eigenvalues = np.linalg.eigvalsh(J.T @ J)
    return eigenvalues[0] / eigenvalues[-1]


def depth_motion(target, source, start):
    """register() and whether its pair holds (enough overlap, no sliding direction)."""
    T, fitness = register(target, source, start)
    return T, fitness >= MIN_FITNESS and conditioning(target, source, T) >= MIN_CONDITIONING


def main():
    args = sys.argv[1:]
    if not args or args[0].startswith("-"):
        print(__doc__, file=sys.stderr)
        return 2
    dataset_dir = args.pop(0)
    robot_id, step, named = None, 10, []
    while args:
        a = args.pop(0)
        if a == "--robot" and args:
            robot_id = args.pop(0)
        elif a == "--step" and args:
            step = int(args.pop(0))
        elif "=" in a:
            named.append(tuple(a.split("=", 1)))
        else:
            print(__doc__, file=sys.stderr)
            return 2
    clouds = DepthClouds(dataset_dir, robot_id)
    truth = read_tum(clouds.groundtruth)
    trajectories = [("ground truth", truth)] + [(n, read_tum(p)) for n, p in named]
    stamps = {n: sorted(t) for n, t in trajectories}
    frame_stamps = [t for t, _ in clouds.frames]
    errors = {n: [] for n, _ in trajectories}  # (against the depth, against the ground truth)
    left_out, unposed = 0, 0
    for i in range(0, len(frame_stamps), step):
        if frame_stamps[i] + DELTA_S > frame_stamps[-1] + STAMP_TOLERANCE_S:
            break
        j = nearest(frame_stamps, frame_stamps[i] + DELTA_S)
        if abs(frame_stamps[j] - frame_stamps[i] - DELTA_S) > 0.1 * DELTA_S:
            continue  # a gap in the recording: no frame 1 s later
        poses = {n: (entry_at(poses_of, stamps[n], frame_stamps[i]),
                     entry_at(poses_of, stamps[n], frame_stamps[j]))
                 for n, poses_of in trajectories}
        if any(a is None or b is None for a, b in poses.values()):
            unposed += 1
            continue
        Ti, Tj = poses["ground truth"]
        truth_motion = np.linalg.inv(Ti) @ Tj
        measured, held = depth_motion(clouds.cloud(i), clouds.cloud(j), truth_motion)
        clouds.forget_before(i + 1)
        if not held:
            left_out += 1
            continue
        for n, (a, b) in poses.items():
            motion = np.linalg.inv(a) @ b
            errors[n].append(motion_error(measured, motion) + motion_error(truth_motion, motion))
    print("1 s motions against the depth images' own registration (Open3D point-to-plane ICP "
          "started at the ground truth's motion): %d pairs, %d left out (fitness < %.1f or "
          "conditioning < %g), %d without a pose in every trajectory"
          % (len(errors["ground truth"]), left_out, MIN_FITNESS, MIN_CONDITIONING, unposed))
    if not errors["ground truth"]:
        print("no pair to judge")
        return 1
    print("%-16s%30s%30s" % ("", "against the depth", "against the ground truth"))
    print("%-16s%10s%10s%10s%10s%10s%10s" % ("", "rms cm", "median cm", "rms deg",
                                             "rms cm", "median cm", "rms deg"))
    for n, e in errors.items():
        e = np.array(e).reshape(-1, 4)
        rms, median = np.sqrt(np.mean(e ** 2, axis=0)), np.median(e[:, [0, 2]], axis=0)
        print("%-16s%10.3f%10.3f%10.3f%10.3f%10.3f%10.3f"
              % (n, 100 * rms[0], 100 * median[0], rms[1], 100 * rms[2], 100 * median[1], rms[3]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
