#!/usr/bin/env python3
"""Writes the ATE / RPE fixture of hansel-odometry's metrics test.

A deterministic ground-truth trajectory (a 6 m planar loop with height and attitude
wobble) and a drifting, noisy estimate in a different frame, in TUM format, and the
statistics that evo computes for them:

    evo_ape tum gt.txt est.txt --align                      (APE, translation part)
    evo_rpe tum gt.txt est.txt --align --delta 1 --delta_unit m

Usage (evo from PyPI):
    python3 -m venv /tmp/evo && /tmp/evo/bin/pip install evo numpy
    /tmp/evo/bin/python scripts/make_ate_fixture.py fixtures/ate
"""
import json
import math
import sys
from pathlib import Path

import numpy as np
from evo.core import metrics, sync
from evo.core.units import Unit
from evo.tools import file_interface
from scipy.spatial.transform import Rotation


def write_tum(path, stamps, xyz, quat_xyzw):
    with open(path, "w") as f:
        f.write("# timestamp tx ty tz qx qy qz qw\n")
        for t, p, q in zip(stamps, xyz, quat_xyzw):
            f.write("%.6f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n" % (t, *p, *q))


def main(out):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(20240501)
    n = 300
    stamps = np.arange(n) * 0.05
    s = np.linspace(0, 2 * math.pi, n)
    gt_xyz = np.stack([1.2 * np.cos(s), 0.8 * np.sin(2 * s) + 0.5 * s, 0.2 + 0.01 * np.sin(5 * s)], axis=1)
    yaw = s + 0.3 * np.sin(3 * s)
    gt_rot = Rotation.from_euler("zyx", np.stack([yaw, 0.02 * np.sin(4 * s), 0.01 * np.cos(6 * s)], axis=1))
    # Estimate: drift (growing yaw and scale-free position error), noise, then an
    # arbitrary rigid transform (as a VO frame differs from the world frame).
    drift = Rotation.from_euler("z", (0.05 * s)[:, None])
    est_xyz = drift.apply(gt_xyz) + rng.normal(0, 0.01, gt_xyz.shape) + np.outer(s, [0.01, -0.02, 0.005])
    est_rot = drift * gt_rot * Rotation.from_rotvec(rng.normal(0, 0.005, (n, 3)))
    T = Rotation.from_euler("xyz", [0.3, -0.2, 1.1])
    est_xyz = T.apply(est_xyz) + np.array([0.5, -1.0, 2.0])
    est_rot = T * est_rot
    write_tum(out / "gt.txt", stamps, gt_xyz, gt_rot.as_quat())
    write_tum(out / "est.txt", stamps, est_xyz, est_rot.as_quat())

    ref = file_interface.read_tum_trajectory_file(str(out / "gt.txt"))
    est = file_interface.read_tum_trajectory_file(str(out / "est.txt"))
    ref, est = sync.associate_trajectories(ref, est)
    est.align(ref, correct_scale=False)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref, est))
    rpe = metrics.RPE(metrics.PoseRelation.translation_part, delta=1.0, delta_unit=Unit.meters, all_pairs=False)
    rpe.process_data((ref, est))
    import evo
    res = {
        "evo_version": evo.__version__,
        "ape_translation_m": ape.get_all_statistics(),
        "rpe_translation_m_delta_1m": rpe.get_all_statistics(),
        "rpe_pairs": len(rpe.delta_ids),
    }
    (out / "evo.json").write_text(json.dumps(res, indent=1) + "\n")
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "fixtures/ate")
