#!/usr/bin/env python3
"""The Open3D anchor of bench_pgo: Open3D 0.16's global optimisation (Levenberg-Marquardt) of a
g2o pose graph (VERTEX_SE3:QUAT / EDGE_SE3:QUAT as bench_pgo writes it), started from its
vertices, first vertex fixed. Writes the graph back with the optimised vertices, for bench_pgo to
evaluate with the same cost function as every other side, and prints the solve's wall time.

usage: open3d_pose_graph.py IN.g2o OUT.g2o
Run it with OMP_NUM_THREADS set: Open3D's dense linear algebra uses that many threads.
"""
import json
import sys
import time

import numpy as np
import open3d as o3d


def matrix_of(x, y, z, qx, qy, qz, qw):
    """4x4 rigid transform of a g2o position and unit quaternion."""
    q = np.array([qw, qx, qy, qz]) / np.linalg.norm([qw, qx, qy, qz])
    T = np.eye(4)
    T[:3, :3] = o3d.geometry.get_rotation_matrix_from_quaternion(q)
    T[:3, 3] = [x, y, z]
    return T


def information_of(upper):
    """g2o's 21 upper-triangle values, ordered (translation, rotation), as Open3D's 6x6
    information, ordered (rotation, translation). The rotation block is kept as the information
    of the rotation vector, the reading SE-Sync's weights and Ceres' pose_graph_3d give it too."""
    g2o = np.zeros((6, 6))
    g2o[np.triu_indices(6)] = upper
    g2o = g2o + g2o.T - np.diag(np.diag(g2o))
    order = [3, 4, 5, 0, 1, 2]
    return g2o[np.ix_(order, order)]


def read_g2o(path):
    vertices, edges = {}, []
    with open(path) as f:
        for line in f:
            fields = line.split()
            if not fields:
                continue
            if fields[0] == "VERTEX_SE3:QUAT":
                vertices[int(fields[1])] = matrix_of(*map(float, fields[2:9]))
            elif fields[0] == "EDGE_SE3:QUAT":
                edges.append((int(fields[1]), int(fields[2]), matrix_of(*map(float, fields[3:10])),
                              information_of(list(map(float, fields[10:31]))), line))
    return vertices, edges


def quaternion_of(R):
    """(qx, qy, qz, qw) of a rotation matrix, by the largest-diagonal branch for accuracy."""
    t = np.trace(R)
    if t > 0:
        s = 2 * np.sqrt(1 + t)
        return [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, s / 4]
    i = int(np.argmax(np.diag(R)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2 * np.sqrt(1 + R[i, i] - R[j, j] - R[k, k])
    q = [0.0, 0.0, 0.0, (R[k, j] - R[j, k]) / s]
    q[i] = s / 4
    q[j] = (R[j, i] + R[i, j]) / s
    q[k] = (R[k, i] + R[i, k]) / s
    return q


def main():
    vertices, edges = read_g2o(sys.argv[1])
    keys = sorted(vertices)
    index = {key: i for i, key in enumerate(keys)}
    graph = o3d.pipelines.registration.PoseGraph()
    for key in keys:
        graph.nodes.append(o3d.pipelines.registration.PoseGraphNode(vertices[key]))
    # g2o's edge i -> j measures T_ij = X_i^-1 X_j; Open3D's edge (source, target, T) is at rest
    # when T = X_target^-1 X_source, so source = j and target = i. Every edge is certain: no line
    # process, no pruning, a plain least-squares solve like the other sides.
    for i, j, T_ij, information, _ in edges:
        graph.edges.append(o3d.pipelines.registration.PoseGraphEdge(
            index[j], index[i], T_ij, information, uncertain=False))
    option = o3d.pipelines.registration.GlobalOptimizationOption(reference_node=0)
    start = time.perf_counter()
    o3d.pipelines.registration.global_optimization(
        graph, o3d.pipelines.registration.GlobalOptimizationLevenbergMarquardt(),
        o3d.pipelines.registration.GlobalOptimizationConvergenceCriteria(), option)
    seconds = time.perf_counter() - start
    with open(sys.argv[2], "w") as out:
        for key, node in zip(keys, graph.nodes):
            T = np.asarray(node.pose)
            values = list(T[:3, 3]) + quaternion_of(T[:3, :3])
            out.write(f"VERTEX_SE3:QUAT {key} " + " ".join(f"{v:.17g}" for v in values) + "\n")
        for *_, line in edges:
            out.write(line if line.endswith("\n") else line + "\n")
    print(json.dumps({"seconds": seconds, "nodes": len(keys), "edges": len(edges)}))


if __name__ == "__main__":
    main()
