#!/usr/bin/python3
"""The fusion suite's report (scripts/bench_fusion.sh): per scene, both sides, the ratios and the
verdict against the fusion targets (integration >= 3x Open3D per frame, `map` end to end >= 3x
Open3D's read + integrate + mesh, marching cubes >= 2x, accuracy within 1.1x of Open3D's where a
true surface exists), with the frame counts of every side checked equal.

usage: fusion_suite_report.py OUT_DIR SCENE...   (the tables)
       fusion_suite_report.py --anchor SCENE_DIR (prints the anchor's mesh: the faster Open3D run)
"""
import json
import os
import sys


def load(path):
    with open(path) as f:
        return json.load(f)


def anchor_dir(scene_dir):
    """Open3D's faster run by integration time: spinning is its best on an idle machine, passive
    waiting its best under load, where spinning threads steal cores."""
    runs = [os.path.join(scene_dir, "open3d_" + p) for p in ("ACTIVE", "PASSIVE")]
    runs = [r for r in runs if os.path.exists(os.path.join(r, "open3d.json"))]
    return min(runs, key=lambda r: load(os.path.join(r, "open3d.json"))["integrate_ms_per_frame"])


def read_loads(scene_dir):
    loads = {}
    with open(os.path.join(scene_dir, "loads")) as f:
        for line in f:
            key, value = line.split()
            loads[key] = float(value)
    return loads


def scene_report(out, scene):
    d = os.path.join(out, scene)
    o3d_dir = anchor_dir(d)
    o3d = load(os.path.join(o3d_dir, "open3d.json"))
    ours = {b: load(os.path.join(d, f"ours_bound_{b}", "ours.json")) for b in ("on", "off")}
    stats = load(os.path.join(d, "map", "stats.json"))
    with open(os.path.join(d, "map_time")) as f:
        fields = [float(v) for v in f.read().split()]  # wall s, peak RSS KB, user s, system s
    map_wall, map_rss = fields[0], fields[1] / 1024.0
    map_cpu = fields[2] + fields[3] if len(fields) >= 4 else float("nan")
    loads = read_loads(d)
    on, off = ours["on"], ours["off"]
    print(f"\n### {scene} (anchor: Open3D {os.path.basename(o3d_dir)[7:].lower()} wait; loads "
          + ", ".join(f"{k[5:]} {v:.2f}" for k, v in loads.items()) + ")")
    print(f"| | ours, bound on | ours, bound off | Open3D | Open3D / ours (on, off) |")
    print("|---|---|---|---|---|")

    def row(label, key, fmt="{:.3f}", lower=True):
        a, b, c = on.get(key), off.get(key), o3d.get(key)
        if a is None or c is None:
            return
        r = (c / a, c / b) if lower else (a / c, b / c)
        print(f"| {label} | {fmt.format(a)} | {fmt.format(b)} | {fmt.format(c)} "
              f"| {r[0]:.2f}x, {r[1]:.2f}x |")

    row("integration, ms/frame (mean)", "integrate_ms_per_frame")
    row("integration, ms/frame (median)", "integrate_ms_median")
    row("integration, CPU ms/frame", "integrate_cpu_ms_per_frame")
    row("marching cubes, s", "mesh_seconds")
    row("read + integrate + mesh in line, s", "end_to_end_seconds")
    row("read + integrate + mesh in line, CPU s", "end_to_end_cpu_seconds")
    print(f"| reading (decoding depth + colour), ms/frame | {on['read_ms_per_frame']:.2f} "
          f"| {off['read_ms_per_frame']:.2f} | | |")
    e2e_map = o3d["end_to_end_seconds"] / map_wall
    print(f"| `multimesh map`, whole process, s (library defaults: bound "
          f"{'on' if stats.get('bound_behind_band', True) else 'off'}) | {map_wall:.3f} | "
          f"| {o3d['end_to_end_seconds']:.3f} | {e2e_map:.2f}x |")
    if "end_to_end_cpu_seconds" in o3d:
        print(f"| `multimesh map`, whole process, CPU s | {map_cpu:.3f} | "
              f"| {o3d['end_to_end_cpu_seconds']:.3f} | {o3d['end_to_end_cpu_seconds'] / map_cpu:.2f}x |")
    print(f"| peak RSS, MB (process) | {on['peak_rss_mb']:.0f} (bench_fusion; {on['baseline_rss_mb']:.0f}"
          f" before fusing) | `map`: {map_rss:.0f} | {o3d['peak_rss_mb']:.0f} (python3; "
          f"{o3d['baseline_rss_mb']:.0f} after imports) | |")
    print(f"| TSDF, MB | {on['tsdf_mb']:.1f} | {off['tsdf_mb']:.1f} | | |")
    print(f"| triangles | {on['triangles']} | {off['triangles']} | {o3d['triangles']} | |")
    frames = {"ours on": on["frames"], "ours off": off["frames"], "Open3D": o3d["frames"],
              "map": stats["frames_integrated"]}
    same = len(set(frames.values())) == 1
    print(f"| frames | {on['frames']} | {off['frames']} | {o3d['frames']} | map {stats['frames_integrated']}:"
          f" {'equal' if same else 'DIFFERENT'} |")
    verdict = {"frames equal": same}
    # Judged at the library's defaults (bound on), which `multimesh map` and the pipeline use.
    integ = o3d["integrate_ms_per_frame"] / on["integrate_ms_per_frame"]
    verdict[f"integration >= 3x ({integ:.2f}x, default)"] = integ >= 3
    verdict[f"map end to end >= 3x ({e2e_map:.2f}x)"] = e2e_map >= 3
    mc = o3d["mesh_seconds"] / on["mesh_seconds"]
    verdict[f"marching cubes >= 2x ({mc:.2f}x)"] = mc >= 2
    if "accuracy_mean_mm" in on:
        print(f"| accuracy: mean distance to the true surface, mm | {on['accuracy_mean_mm']:.2f} "
              f"| {off['accuracy_mean_mm']:.2f} | {on['other_accuracy_mean_mm']:.2f} "
              f"| {on['accuracy_mean_mm'] / on['other_accuracy_mean_mm']:.2f}, "
              f"{off['accuracy_mean_mm'] / on['other_accuracy_mean_mm']:.2f} (ours / Open3D) |")
        print(f"| accuracy, median, mm | {on['accuracy_median_mm']:.2f} | {off['accuracy_median_mm']:.2f} "
              f"| {on['other_accuracy_median_mm']:.2f} | |")
        print(f"| completeness (true surface within 2.5 voxels) | {on['completeness']:.3f} "
              f"| {off['completeness']:.3f} | {on['other_completeness']:.3f} | |")
        acc = on["accuracy_mean_mm"] / on["other_accuracy_mean_mm"]
        verdict[f"accuracy within 1.1x ({acc:.2f}x, default)"] = acc <= 1.1
        print(f"accuracy at the default (bound on) / bound off: {on['accuracy_mean_mm']:.3f} / "
              f"{off['accuracy_mean_mm']:.3f} mm ({on['accuracy_mean_mm'] / off['accuracy_mean_mm']:.3f})")
    else:
        print(f"| mean distance ours <-> Open3D, mm | {1000 * on['symmetric_mean_distance']:.2f} "
              f"| {1000 * off['symmetric_mean_distance']:.2f} | | |")
    busy = [k for k, v in loads.items() if k != "load_end" and v > 1.0]
    print("targets: " + "; ".join(f"{k}: {'met' if v else 'NOT MET'}" for k, v in verdict.items()))
    if busy:
        print("NOT AN IDLE RUN: load above 1 before " + ", ".join(k[5:] for k in busy)
              + ": the wall-clock ratios are no evidence for the targets")
    return all(verdict.values()) and not busy


def main():
    args = sys.argv[1:]
    if len(args) == 2 and args[0] == "--anchor":
        print(os.path.join(anchor_dir(args[1]), "open3d.ply"))
        return 0
    if len(args) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    out, scenes = args[0], args[1:]
    results = {scene: scene_report(out, scene) for scene in scenes}
    print("\nsuite: " + ", ".join(f"{s} {'MET' if ok else 'NOT MET'}" for s, ok in results.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
