#!/usr/bin/python3
"""Fusion benchmark, the anchor's side: Open3D 0.16's legacy ScalableTSDFVolume (CPU) on the first
robot of a dataset in our format, with the settings of bench_fusion.cpp (by default 2 cm voxels,
8 cm truncation, depth (0, 4] m, colour). Reads each frame in line, as bench_fusion does; times
integrate() per frame, extract_triangle_mesh(), and the whole read + integrate + mesh; writes the
mesh (for the surface-distance checks) and a JSON report.

usage: /usr/bin/python3 bench/open3d_fusion.py DATASET_DIR OUT_DIR [--frames N] [--no-color]
           [--voxel M] [--trunc M] [--max-depth M]
(Debian's python3-open3d; the pyenv python on PATH has no open3d.)
"""
import bisect
import json
import os
import resource
import sys
import time

import numpy as np
import open3d as o3d
import yaml


def read_list(path):
    entries = []
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            parts = line.split()
            entries.append((float(parts[0]), parts[1:]))
    return entries


def pose_matrix(values):
    tx, ty, tz, qx, qy, qz, qw = map(float, values)
    q = np.array([qw, qx, qy, qz])
    q /= np.linalg.norm(q)
    T = np.eye(4)
    T[:3, :3] = o3d.geometry.get_rotation_matrix_from_quaternion(q)
    T[:3, 3] = [tx, ty, tz]
    return T


def rss_mb():
    """Resident set size of this process now, MB (the interpreter, numpy and Open3D loaded)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def option(args, name, default):
    return float(args[args.index(name) + 1]) if name in args else default


def main():
    args = sys.argv[1:]
    if len(args) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    dataset_dir, out_dir = args[0], args[1]
    max_frames = int(args[args.index("--frames") + 1]) if "--frames" in args else 0
    use_color = "--no-color" not in args
    voxel = option(args, "--voxel", 0.02)
    trunc = option(args, "--trunc", 0.08)
    max_depth = option(args, "--max-depth", 4.0)
    manifest = yaml.safe_load(open(os.path.join(dataset_dir, "dataset.yaml")))
    cam = manifest["camera"]
    robot = manifest["robots"][0]
    seq = os.path.join(dataset_dir, robot["sequence"])
    depth = read_list(os.path.join(seq, "depth.txt"))
    rgb = read_list(os.path.join(seq, "rgb.txt"))
    rgb_stamps = [t for t, _ in rgb]
    poses = read_list(os.path.join(dataset_dir, robot["groundtruth"]))
    pose_stamps = [t for t, _ in poses]

    def nearest(stamps, t):
        i = bisect.bisect_left(stamps, t)
        best = min((j for j in (i - 1, i) if 0 <= j < len(stamps)), key=lambda j: abs(stamps[j] - t))
        return best, abs(stamps[best] - t)

    intrinsic = o3d.camera.PinholeCameraIntrinsic(
        int(cam["width"]), int(cam["height"]), cam["fx"], cam["fy"], cam["cx"], cam["cy"])
    volume = o3d.pipelines.integration.ScalableTSDFVolume(
        voxel_length=voxel, sdf_trunc=trunc,
        color_type=(o3d.pipelines.integration.TSDFVolumeColorType.RGB8 if use_color
                    else o3d.pipelines.integration.TSDFVolumeColorType.NoColor))
    frame_ms = []
    integrate_cpu = 0.0  # process CPU time, all threads: the wall clock also measures other jobs
    baseline_rss = rss_mb()
    run_start, run_cpu_start = time.perf_counter(), time.process_time()
    for t, (depth_path,) in depth:
        if max_frames and len(frame_ms) >= max_frames:
            break
        p, dt = nearest(pose_stamps, t)
        if dt > 1e-4:
            continue  # the benchmark data has a pose at every depth stamp
        depth_image = o3d.io.read_image(os.path.join(seq, depth_path))
        c, cdt = nearest(rgb_stamps, t)
        if use_color and cdt <= 0.02:
            color_image = o3d.io.read_image(os.path.join(seq, rgb[c][1][0]))
        else:
            color_image = o3d.geometry.Image(
                np.zeros((int(cam["height"]), int(cam["width"]), 3), dtype=np.uint8))
        rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
            color_image, depth_image, depth_scale=float(cam["depth_scale"]), depth_trunc=max_depth,
            convert_rgb_to_intensity=False)
        extrinsic = np.linalg.inv(pose_matrix(poses[p][1]))  # world -> camera
        start, cpu_start = time.perf_counter(), time.process_time()
        volume.integrate(rgbd, intrinsic, extrinsic)
        integrate_cpu += time.process_time() - cpu_start
        frame_ms.append(1000.0 * (time.perf_counter() - start))
    if not frame_ms:
        print("open3d_fusion: no frame could be used", file=sys.stderr)
        return 1
    start, cpu_start = time.perf_counter(), time.process_time()
    mesh = volume.extract_triangle_mesh()
    mesh_seconds = time.perf_counter() - start
    end_to_end_seconds = time.perf_counter() - run_start
    end_to_end_cpu = time.process_time() - run_cpu_start
    mesh_cpu = time.process_time() - cpu_start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    os.makedirs(out_dir, exist_ok=True)
    o3d.io.write_triangle_mesh(os.path.join(out_dir, "open3d.ply"), mesh)
    s = sorted(frame_ms)
    report = {
        "frames": len(frame_ms),
        "integrate_ms_per_frame": sum(frame_ms) / len(frame_ms),
        "integrate_ms_median": s[len(s) // 2],
        "integrate_ms_p90": s[len(s) * 9 // 10],
        "integrate_cpu_ms_per_frame": 1000.0 * integrate_cpu / len(frame_ms),
        "mesh_seconds": mesh_seconds,
        "mesh_cpu_seconds": mesh_cpu,
        "end_to_end_seconds": end_to_end_seconds,
        "end_to_end_cpu_seconds": end_to_end_cpu,
        "peak_rss_mb": peak,
        "baseline_rss_mb": baseline_rss,
        "rss_process": "python3 (interpreter, numpy, Open3D): one frame, the TSDF and the mesh",
        "vertices": len(mesh.vertices),
        "triangles": len(mesh.triangles),
    }
    with open(os.path.join(out_dir, "open3d.json"), "w") as f:
        json.dump(report, f, indent=2)
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
